//! `fulcrum fit-wall`: the round trip — probe a model with known parameters, fit it, get the
//! parameters back — for every candidate, without noise and with 1 % force noise.

use fulcrum_experiments::fit::{Candidate, Sample, fit, predict};
use fulcrum_experiments::probe::{Protocol, probe_wall};
use fulcrum_sim::body_wall::BodyWallSection;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn probe(candidate: Candidate, truth: &[f64], protocol: Protocol) -> Vec<Sample> {
    let section = BodyWallSection {
        lateral: candidate.model(truth),
        inclination: None,
        axial_friction: None,
        anisotropy: None,
    };
    probe_wall(
        &section,
        &protocol,
        1e-3,
        1,
        -Vector3::z_axis(),
        Vector3::x(),
    )
    .expect("probes")
    .samples
    .into_iter()
    .map(|s| Sample {
        t: s.t,
        deflection: s.deflection,
        velocity: s.velocity,
        force: s.force,
    })
    .collect()
}

/// Each candidate, its true parameters and a protocol that excites all of them: a sine for the
/// memoryless models (stiffness and damping, the amplitude reaching into the nonlinearity), a
/// ramp and hold for the viscoelastic ones (instantaneous and relaxed stiffness, the time
/// constant).
fn named(kind: &str) -> Candidate {
    Candidate::parse(kind).expect("a fittable model")
}

fn cases() -> Vec<(Candidate, Vec<f64>, Protocol)> {
    let sine = Protocol::Sine {
        amplitude: 0.005,
        frequency: 1.0,
        cycles: 3.0,
    };
    let ramp = Protocol::RampHold {
        amplitude: 0.005,
        ramp: 0.1,
        hold: 2.0,
    };
    vec![
        (named("linear"), vec![2000.0, 5.0], sine),
        (named("exponential"), vec![1500.0, 0.004, 8.0], sine),
        (
            named("standard-linear-solid"),
            vec![1000.0, 2000.0, 0.2],
            ramp,
        ),
        // Faster, so that the deflection-rate damping is 6 % of the force, not 0.1 % (at 1 Hz a
        // 1 % noise leaves λ undetermined: ± 50 %).
        (
            named("hunt-crossley"),
            vec![5e4, 1.5, 2e4],
            Protocol::Sine {
                amplitude: 0.005,
                frequency: 5.0,
                cycles: 3.0,
            },
        ),
        (
            named("quasi-linear-viscoelastic"),
            vec![1500.0, 0.004, 0.4, 0.3],
            ramp,
        ),
    ]
}

#[test]
fn every_model_fits_back_to_its_own_parameters_without_noise() {
    for (c, truth, protocol) in cases() {
        let samples = probe(c, &truth, protocol);
        let f = fit(c, &samples).expect("fits");
        // Noise-free data of the model itself: the optimum is the truth; LM stops within its
        // tolerances (1e-8 relative on the objective), far inside 1e-4 on each parameter.
        for (k, (p, t)) in f.params.iter().zip(&truth).enumerate() {
            assert!(
                (p - t).abs() <= 1e-4 * t.abs(),
                "{}: parameter {k} = {p}, truth {t} ({f:?})",
                c.name()
            );
        }
        let peak = samples.iter().map(|s| s.force.abs()).fold(0.0, f64::max);
        assert!(f.rms < 1e-6 * peak, "{}: rms {}", c.name(), f.rms);
    }
}

#[test]
fn every_model_fits_back_within_its_standard_errors_with_noise() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for (c, truth, protocol) in cases() {
        let mut samples = probe(c, &truth, protocol);
        let peak = samples.iter().map(|s| s.force.abs()).fold(0.0, f64::max);
        // 1 % of the peak force, white.
        let noise = Normal::new(0.0, 0.01 * peak).expect("a normal");
        for s in &mut samples {
            s.force += noise.sample(&mut rng);
        }
        let f = fit(c, &samples).expect("fits");
        // Unbiased least squares: each estimate within 5 of its standard errors of the truth
        // (a 5σ miss has odds of 6e-7 per parameter), and the errors themselves small: within
        // 5 % of each parameter (thousands of samples at 1 % noise).
        for (k, ((p, se), t)) in f.params.iter().zip(&f.std_errors).zip(&truth).enumerate() {
            let se = &se.unwrap_or_else(|| panic!("{}: parameter {k} undetermined", c.name()));
            assert!(
                (p - t).abs() <= 5.0 * se + 1e-12,
                "{}: parameter {k} = {p} ± {se}, truth {t}",
                c.name()
            );
            assert!(
                *se < 0.05 * t.abs(),
                "{}: parameter {k} ± {se} of {t}",
                c.name()
            );
        }
        // The residual is the noise.
        assert!(
            (f.rms / (0.01 * peak) - 1.0).abs() < 0.1,
            "{}: rms {}",
            c.name(),
            f.rms
        );
    }
}

#[test]
fn the_true_model_ranks_first_on_its_own_data() {
    for (c, truth, protocol) in cases() {
        let samples = probe(c, &truth, protocol);
        let fits: Vec<_> = Candidate::all()
            .into_iter()
            .map(|m| fit(m, &samples).expect("fits"))
            .collect();
        let own = fits.iter().find(|f| f.candidate == c).expect("own fit");
        // Nested models (linear ⊂ exponential as δ₀ → ∞, SLS ⊂ QLV as δ₀ → ∞) may tie: no other
        // model explains the data better by more than the rounding of a perfect fit.
        for f in &fits {
            assert!(
                f.rms >= own.rms - 1e-9 * samples.iter().map(|s| s.force.abs()).fold(0.0, f64::max),
                "{} data: {} fits better ({} vs {})",
                c.name(),
                f.candidate.name(),
                f.rms,
                own.rms
            );
        }
        // The fitted model's own prediction gives back the RMS the fit reports.
        let pred = predict(&c.model(&own.params), &samples);
        let rss: f64 = pred
            .iter()
            .zip(&samples)
            .map(|(p, s)| (p - s.force).powi(2))
            .sum();
        let rms = (rss / samples.len() as f64).sqrt();
        assert!(
            (rms - own.rms).abs() <= 1e-9 * rms.max(1e-12),
            "{rms} vs {}",
            own.rms
        );
    }
}

/// What fit-wall.toml holds for each model reads back through the scene schema as exactly the
/// fitted model, and passes the scene's checks: ready to paste.
#[test]
fn each_fitted_section_reads_back_as_its_model() {
    for (c, truth, protocol) in cases() {
        let samples = probe(c, &truth, protocol);
        let f = fit(c, &samples).expect("fits");
        let text = f.toml();
        let table: toml::Table = text.parse().unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(table.len(), 1, "{text}");
        let section: BodyWallSection = table["body_wall"]
            .clone()
            .try_into()
            .unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(section.validate(), Ok(()), "{text}");
        assert_eq!(section.lateral, c.model(&f.params), "{text}");
    }
}

#[test]
fn fit_wall_offers_every_fittable_model_of_the_scene_registry() {
    use fulcrum_sim::scene::LateralModel;
    let offered: Vec<&str> = Candidate::all().iter().map(|c| c.name()).collect();
    let registry: Vec<&str> = LateralModel::fittable().iter().map(|(k, _)| *k).collect();
    assert_eq!(offered, registry);
    // Every offered name is a kind a scene can name, and the models without a fit (the alias
    // and the measured table) are the only ones left out.
    for k in &offered {
        assert!(LateralModel::KINDS.contains(k), "{k}");
    }
    let left_out: Vec<&&str> = LateralModel::KINDS
        .iter()
        .filter(|k| !offered.contains(k))
        .collect();
    assert_eq!(left_out, [&"kelvin-voigt", &"table"]);
    assert_eq!(
        Candidate::default_list(),
        "linear,exponential,standard-linear-solid,hunt-crossley,quasi-linear-viscoelastic"
    );
    let e = Candidate::parse("kelvin-voigt").expect_err("not fittable");
    assert!(
        e.to_string()
            .contains("hunt-crossley or quasi-linear-viscoelastic"),
        "{e}"
    );
}

/// A record file of `force(t, deflection)` over a 1 Hz sine of 5 mm, 500 samples.
fn record_file(dir: &std::path::Path, force: impl Fn(f64) -> f64) -> std::path::PathBuf {
    let rows: String = (0..500)
        .map(|k| {
            let t = k as f64 * 2e-3;
            let d = 0.005 * (std::f64::consts::TAU * t).sin();
            format!("{t},{d},{:e}\n", force(d))
        })
        .collect();
    let p = dir.join("record.csv");
    std::fs::write(&p, format!("t,deflection,force\n{rows}")).expect("writes");
    p
}

#[test]
fn a_record_with_the_opposite_sign_convention_is_refused_not_fitted_with_negative_stiffness() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = record_file(dir.path(), |d| -2000.0 * d);
    let e = fulcrum_experiments::fit::read_record(&p).expect_err("refused");
    let text = e.to_string();
    assert!(
        text.contains("opposite sign convention") && text.contains("record.csv"),
        "{text}"
    );
    // The same record the right way round fits a positive stiffness.
    let p = record_file(dir.path(), |d| 2000.0 * d);
    let samples = fulcrum_experiments::fit::read_record(&p).expect("reads");
    let f = fit(named("linear"), &samples).expect("fits");
    assert!((f.params[0] - 2000.0).abs() < 1e-6, "{:?}", f.params);
}

#[test]
fn a_fit_with_statistics_out_of_range_or_parameters_the_model_refuses_is_an_error() {
    let dir = tempfile::tempdir().expect("tmp");
    // Forces of 1e300 N: the reader refuses them (beyond any physical magnitude, with the line);
    // given to the fit directly, the squares overflow and no model is reported (RMS inf, ΔAIC
    // NaN before).
    let p = record_file(dir.path(), |d| 2e302 * d);
    let e = fulcrum_experiments::fit::read_record(&p).expect_err("refused");
    assert!(
        e.to_string().contains("record.csv:3: column `force`"),
        "{e}"
    );
    let samples: Vec<Sample> = (0..500)
        .map(|k| {
            let t = k as f64 * 2e-3;
            let d = 0.005 * (std::f64::consts::TAU * t).sin();
            Sample {
                t,
                deflection: d,
                velocity: 0.005 * std::f64::consts::TAU * (std::f64::consts::TAU * t).cos(),
                force: 2e302 * d,
            }
        })
        .collect();
    for c in Candidate::all() {
        match fit(c, &samples) {
            Err(e) => assert!(e.starts_with(c.name()), "{e}"),
            Ok(f) => assert!(
                f.rms.is_finite() && f.aic.is_finite(),
                "{} reported with RMS {} AIC {}",
                c.name(),
                f.rms,
                f.aic
            ),
        }
    }
    // A softening record (the force falls below its secant as the deflection grows), which no
    // candidate describes: whatever is reported is a section a scene loads, with standard errors
    // that are measurements (> 0) or "undetermined" (None), never ± 0.
    let p = record_file(dir.path(), |d| 2000.0 * d - 2e7 * d * d * d);
    let samples = fulcrum_experiments::fit::read_record(&p).expect("reads");
    for c in Candidate::all() {
        if let Ok(f) = fit(c, &samples) {
            let toml = f.toml();
            let section: toml::Table = toml.parse().expect("toml");
            let wall: BodyWallSection = section["body_wall"].clone().try_into().expect("a section");
            wall.validate()
                .unwrap_or_else(|e| panic!("{} wrote an invalid section: {e:?}\n{toml}", c.name()));
            assert!(
                f.std_errors.iter().flatten().all(|se| *se > 0.0),
                "{:?}",
                f.std_errors
            );
        }
    }
}

#[test]
fn a_long_record_is_fitted_at_its_own_rate_not_biased_by_the_coarse_start() {
    // 60 000 samples at 1 kHz of a standard linear solid with a 20 ms time constant: the coarse
    // pass fits every 3rd sample (3 ms spacing, comparable to the time constant, so its model is
    // integrated wrongly), the whole-record pass from there fits at 1 ms and must give the truth.
    let c = named("standard-linear-solid");
    let truth = [1000.0, 2000.0, 0.02];
    let samples = probe(
        c,
        &truth,
        Protocol::Steps {
            amplitude: 0.005,
            count: 6,
            ramp: 0.05,
            hold: 9.95,
        },
    );
    assert!(samples.len() > 2 * fulcrum_experiments::fit::COARSE_FIT_SAMPLES);
    let f = fit(c, &samples).expect("fits");
    // Noise-free data of the model itself, as in the round trip above: within 1e-4 of the truth.
    for (p, t) in f.params.iter().zip(&truth) {
        assert!(
            (p - t).abs() <= 1e-4 * t,
            "{:?} against {truth:?}",
            f.params
        );
    }
    assert!(f.converged);
    // The coarse record alone (what `--max-samples 20000` fits) is biased well beyond that:
    // the point of fitting the whole record at its own rate.
    let (coarse, stride) = fulcrum_experiments::fit::decimate(&samples, 20_000);
    assert_eq!(stride, 3);
    let g = fit(c, &coarse).expect("fits");
    let bias = (g.params[2] - truth[2]).abs() / truth[2];
    assert!(
        bias > 1e-3,
        "coarse relaxation time {} (bias {bias})",
        g.params[2]
    );
}
