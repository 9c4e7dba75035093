//! The virtual probe (`fulcrum probe-wall`): each lateral model's probe curve equals its closed
//! form under the protocol's prescribed deflection.

use fulcrum_experiments::probe::{ProbeSample, Protocol, probe_wall};
use fulcrum_sim::body_wall::{
    BodyWallSection, ElasticResponse, ExponentialStiffening, ForceTable, HuntCrossley,
    LinearSpringDamper, QuasiLinearViscoelastic, StandardLinearSolid,
};
use fulcrum_sim::scene::LateralModel;
use nalgebra::Vector3;

fn section(lateral: LateralModel) -> BodyWallSection {
    BodyWallSection {
        lateral,
        inclination: None,
        axial_friction: None,
        anisotropy: None,
    }
}

fn probe(lateral: LateralModel, protocol: Protocol) -> Vec<ProbeSample> {
    probe_wall(
        &section(lateral),
        &protocol,
        1e-3,
        1,
        -Vector3::z_axis(),
        Vector3::new(1.0, 0.0, 0.0),
    )
    .expect("probes")
    .samples
}

const RAMP: Protocol = Protocol::RampHold {
    amplitude: 0.003,
    ramp: 0.2,
    hold: 1.0,
};
const SINE: Protocol = Protocol::Sine {
    amplitude: 0.003,
    frequency: 2.0,
    cycles: 2.0,
};

/// The largest |probe − closed form| relative to the largest |force|.
fn worst(samples: &[ProbeSample], closed: impl Fn(&ProbeSample) -> f64) -> f64 {
    let scale = samples.iter().map(|s| s.force.abs()).fold(0.0, f64::max);
    samples
        .iter()
        .map(|s| (s.force - closed(s)).abs() / scale)
        .fold(0.0, f64::max)
}

#[test]
fn memoryless_models_give_their_closed_forms_on_a_sine() {
    // Rounding only: these models are evaluated at the prescribed state itself.
    let linear = LateralModel::Linear(LinearSpringDamper {
        stiffness: 2000.0,
        damping: 5.0,
    });
    let s = probe(linear, SINE);
    assert!(worst(&s, |s| 2000.0 * s.deflection + 5.0 * s.velocity) < 1e-12);
    // A sine crosses zero: the force is odd in the deflection.
    assert!(s.iter().any(|x| x.deflection < -0.002 && x.force < -3.0));

    let exp = LateralModel::Exponential(ExponentialStiffening {
        stiffness: 1000.0,
        length: 0.002,
        damping: 0.0,
    });
    let s = probe(exp, SINE);
    assert!(
        worst(&s, |s| {
            s.deflection.signum() * 1000.0 * 0.002 * (s.deflection.abs() / 0.002).exp_m1()
        }) < 1e-12
    );

    let (k, n, lambda) = (5e4, 1.5, 1000.0);
    let s = probe(
        LateralModel::HuntCrossley(HuntCrossley::new(k, n, lambda)),
        SINE,
    );
    assert!(
        worst(&s, |s| {
            let x = s.deflection.abs();
            let rate = s.deflection.signum() * s.velocity;
            s.deflection.signum() * (k * x.powf(n) + lambda * x.powf(n) * rate).max(0.0)
        }) < 1e-12
    );

    let points = vec![[0.0, 0.0], [0.001, 1.0], [0.002, 2.6], [0.003, 5.2]];
    let table = ForceTable::from_points(points, 0.0).expect("table");
    let curve = table.curve().expect("curve").clone();
    let s = probe(LateralModel::Table(table), SINE);
    assert!(
        worst(&s, |s| s.deflection.signum()
            * curve.force(s.deflection.abs()))
            < 1e-12
    );
}

#[test]
fn viscoelastic_models_give_their_ramp_and_hold_closed_forms() {
    let (rate, ramp) = (0.003 / 0.2, 0.2);
    // QLV, linear response: k R [g∞ t + Σ gᵢ τᵢ (1 − e^{−t/τᵢ})] on the ramp, each term decaying
    // by e^{−(t−T)/τᵢ} in the hold. The recursion is exact for a response linear in time over a
    // step: rounding only.
    let (k, g_inf, prony) = (3000.0, 0.4, vec![[0.4, 0.05], [0.2, 1.0]]);
    let qlv = QuasiLinearViscoelastic::new(ElasticResponse::Linear, k, None, g_inf, prony.clone());
    let s = probe(LateralModel::QuasiLinearViscoelastic(qlv), RAMP);
    let closed_qlv = |t: f64| {
        let tr = t.min(ramp);
        let terms: f64 = prony
            .iter()
            .map(|[g, tau]| g * tau * (1.0 - (-tr / tau).exp()) * (-(t - tr) / tau).exp())
            .sum();
        k * rate * (g_inf * tr + terms)
    };
    let w = worst(&s, |s| closed_qlv(s.t));
    assert!(w < 1e-9, "qlv {w}");
    // Relaxation: in the 1 s hold the force falls from its peak towards g∞ k δ (the 50 ms term
    // is gone, the 1 s term down to e⁻¹: 69 % of the peak here).
    let peak = s.iter().map(|x| x.force).fold(0.0, f64::max);
    let last = s.last().expect("samples").force;
    assert!(
        last < 0.75 * peak && last > g_inf * k * 0.003,
        "{peak} → {last}"
    );

    // Standard linear solid: k∞ δ + k₁ R τ (1 − e^{−t/τ}) on the ramp, the arm decaying after.
    let (k_inf, k1, tau) = (1000.0, 2000.0, 0.2);
    let sls = StandardLinearSolid::new(k_inf, k1, tau);
    let s = probe(LateralModel::StandardLinearSolid(sls), RAMP);
    let w = worst(&s, |s| {
        let tr = s.t.min(ramp);
        k_inf * s.deflection
            + k1 * rate * tau * (1.0 - (-tr / tau).exp()) * (-(s.t - tr) / tau).exp()
    });
    assert!(w < 1e-9, "sls {w}");
}

#[test]
fn protocols_are_checked_and_shaped() {
    let steps = Protocol::Steps {
        amplitude: 0.004,
        count: 4,
        ramp: 0.05,
        hold: 0.5,
    };
    assert_eq!(steps.at(0.0), (0.0, 0.02));
    assert_eq!(steps.at(0.3), (0.001, 0.0));
    assert!((steps.at(0.575).0 - 0.0015).abs() < 1e-15);
    assert_eq!(steps.at(2.2), (0.004, 0.0));
    assert!((steps.duration() - 2.2).abs() < 1e-12);
    let bad = Protocol::RampHold {
        amplitude: 1.0,
        ramp: 0.1,
        hold: 1.0,
    };
    assert!(
        bad.validate()
            .expect_err("1 m")
            .to_string()
            .contains("--amplitude")
    );
    let bad = Protocol::Sine {
        amplitude: 0.001,
        frequency: f64::NAN,
        cycles: 1.0,
    };
    assert!(
        bad.validate()
            .expect_err("NaN")
            .to_string()
            .contains("--frequency")
    );
    // A long hold at the finest dt is refused before anything is reserved (1e10 samples).
    let long = Protocol::RampHold {
        amplitude: 0.001,
        ramp: 0.1,
        hold: 1e4,
    };
    let wall = section(LateralModel::Linear(LinearSpringDamper {
        stiffness: 2000.0,
        damping: 0.0,
    }));
    let e = probe_wall(&wall, &long, 1e-6, 1, -Vector3::z_axis(), Vector3::x())
        .expect_err("1e10 samples")
        .to_string();
    assert!(e.contains("samples"), "{e}");
}

#[test]
fn an_anisotropic_wall_probes_stiffer_along_its_axis() {
    use fulcrum_sim::body_wall::AnisotropySection;
    let linear = LateralModel::Linear(LinearSpringDamper {
        stiffness: 2000.0,
        damping: 0.0,
    });
    let wall = BodyWallSection {
        anisotropy: Some(AnisotropySection {
            axis: [1.0, 0.0, 0.0],
            ratio: 3.0,
        }),
        ..section(linear)
    };
    let along = |direction: Vector3<f64>| {
        probe_wall(&wall, &SINE, 1e-3, 1, -Vector3::z_axis(), direction)
            .expect("probes")
            .samples
    };
    // k (I + (r − 1) â âᵀ): r k along the axis, k across it.
    assert!(worst(&along(Vector3::x()), |s| 6000.0 * s.deflection) < 1e-12);
    assert!(worst(&along(Vector3::y()), |s| 2000.0 * s.deflection) < 1e-12);
}

#[test]
fn a_force_that_goes_non_finite_stops_the_probe_and_keeps_the_samples_before() {
    // k ℓ e^(δ/ℓ) passes 1e9 N once δ > ℓ ln(1e9 / (k ℓ)) ≈ 27 ℓ: with ℓ = 1 µm, at δ ≈ 27 µm,
    // about 2 ms into a 0.2 s ramp to 3 mm (and overflows to infinity at δ ≈ 0.71 mm).
    let wall = section(LateralModel::Exponential(ExponentialStiffening {
        stiffness: 2000.0,
        length: 1e-6,
        damping: 0.0,
    }));
    let run = probe_wall(&wall, &RAMP, 1e-3, 1, -Vector3::z_axis(), Vector3::x()).expect("runs");
    let (step, t) = run.diverged.expect("diverges");
    assert_eq!(run.samples.len() as u64, step);
    assert!((0.001..0.003).contains(&t), "t = {t}");
    assert!(run.samples.iter().all(|s| s.force.abs() <= 1e9));
    // A wall that stays finite runs to the end.
    let run = probe_wall(
        &section(LateralModel::Linear(LinearSpringDamper {
            stiffness: 2000.0,
            damping: 0.0,
        })),
        &RAMP,
        1e-3,
        1,
        -Vector3::z_axis(),
        Vector3::x(),
    )
    .expect("runs");
    assert_eq!(run.diverged, None);
    assert_eq!(run.samples.len(), 1200);
}

#[test]
fn a_protocol_the_scene_cannot_sample_is_refused_naming_the_flag() {
    let wall = section(LateralModel::Linear(LinearSpringDamper {
        stiffness: 2000.0,
        damping: 0.0,
    }));
    let probe = |p: Protocol, dt: f64, substeps: usize| {
        probe_wall(&wall, &p, dt, substeps, -Vector3::z_axis(), Vector3::x())
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    // 500 Hz is the Nyquist frequency of dt = 1 ms: every sample would fall on a zero crossing.
    let at_nyquist = Protocol::Sine {
        amplitude: 0.001,
        frequency: 500.0,
        cycles: 10.0,
    };
    let e = probe(at_nyquist, 1e-3, 1).expect_err("Nyquist");
    assert!(
        e.contains("--frequency = 500") && e.contains("500 Hz"),
        "{e}"
    );
    assert!(probe(at_nyquist, 1e-4, 1).is_ok());
    // A ramp shorter than one period is never sampled.
    let short = Protocol::RampHold {
        amplitude: 0.001,
        ramp: 5e-4,
        hold: 0.1,
    };
    let e = probe(short, 1e-3, 1).expect_err("ramp < dt");
    assert!(e.contains("--ramp = 0.0005"), "{e}");
    // The work is bounded in physics steps, substeps included: 9e6 samples × 1000 substeps.
    let long = Protocol::RampHold {
        amplitude: 0.001,
        ramp: 0.1,
        hold: 9000.0,
    };
    let e = probe(long, 1e-3, 1000).expect_err("1e10 physics steps");
    assert!(e.contains("at most 1e8 physics steps"), "{e}");
}

#[test]
fn the_probe_header_is_the_samples_field_names() {
    // The CLI writes ProbeSample::HEADER even with no sample: it must be what serde writes.
    let tmp = tempfile::tempdir().expect("tmp");
    let path = tmp.path().join("p.csv");
    let sample = ProbeSample {
        t: 0.0,
        deflection: 0.0,
        velocity: 0.0,
        force: 0.0,
    };
    fulcrum_experiments::writers::write_rows(&path, &[sample]).expect("writes");
    let text = std::fs::read_to_string(&path).expect("reads");
    assert_eq!(
        text.lines().next(),
        Some(ProbeSample::HEADER.join(",").as_str())
    );
}
