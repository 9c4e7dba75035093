//! The physics world of a scene, end to end: pivoting, energy, long runs, estimators in the loop.

use fulcrum_sim::body_wall::{
    AnisotropySection, ElasticResponse, ForceTable, HuntCrossley, LinearSpringDamper,
    QuasiLinearViscoelastic,
};
use fulcrum_sim::motion::{IncisionMotion, WristCircle};
use fulcrum_sim::range::{NonNegative, Substeps};
use fulcrum_sim::scene::{LateralModel, Scene};
use fulcrum_sim::world::World;
use nalgebra::Vector3;
use std::path::PathBuf;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

fn circle() -> (Scene, PathBuf) {
    let p = scene_path("circle.toml");
    (Scene::load(&p).expect("loads").into_scene(), p)
}

/// The wrist held still at the circle's start point.
fn held(mut s: Scene) -> Scene {
    let circle = s
        .controller
        .target
        .take()
        .expect("circle.toml has a target");
    s.controller.target = Some(WristCircle {
        holds: vec![[0.0, 1e9]],
        ..circle
    });
    s
}

#[test]
fn static_pivot_the_wall_balances_the_instruments_weight_about_the_passive_wrist() {
    // The passive wrist transmits no moment, so at rest the wall's lateral force at depth d
    // balances the instrument's gravity moment about the wrist: F = m g r_com sinθ / d, and the
    // linear wall deflects by δ = F / k. URDF: m = 0.09 kg, COM 0.16 m down the shaft.
    let (mut s, p) = circle();
    s = held(s);
    s.body_wall.axial_friction = None;
    // The wrist bearings' dry friction (0.5 mN·m, ≈ 1 % of the moment) would take part in the
    // balance: the closed form is for a frictionless wrist.
    s.robot.wrist_friction = Some(vec![NonNegative::of(0.0); 3]);
    s.sensors.wrist_noise_std_deg = NonNegative::of(0.0);
    let k = 2000.0;
    s.body_wall.lateral = LateralModel::Linear(LinearSpringDamper {
        stiffness: k,
        damping: 5.0,
    });
    let mut world = World::from_scene(&s, &p).expect("builds");
    let mut r = world.step();
    for _ in 0..2000 {
        r = world.step();
    }
    let d = (r.truth.incision_world - r.truth.wrist_world).norm();
    let tilt = r.truth.dir_world.angle(&-Vector3::z_axis());
    let (m, r_com, g) = (0.09, 0.16, 9.81);
    let expected_force = m * g * r_com * tilt.sin() / d;
    let force = r.body_wall_force_world.norm();
    let expected_deflection = expected_force / k;
    // 2 %: the controller holds the wrist within µm, the wrist joints' damping is negligible at
    // rest; what remains is f32 physics and the wall's tiny axial component of the force.
    assert!(
        (force - expected_force).abs() < 0.02 * expected_force,
        "force {force} vs {expected_force}"
    );
    assert!(
        (r.body_wall_deflection - expected_deflection).abs() < 0.02 * expected_deflection,
        "deflection {} vs {expected_deflection}",
        r.body_wall_deflection
    );
}

/// No gravity, no controller, no friction: the arm and instrument are a passive damped system
/// pre-loaded by an incision that jumped 3 mm sideways. Its energy (kinetic + stored in the wall)
/// may only decrease.
fn energy_only_decays(stiffness: f64, substeps: usize, max_step_rise: f64) {
    let lateral = LateralModel::Linear(LinearSpringDamper {
        stiffness,
        damping: 2.0,
    });
    energy_only_decays_with(
        lateral,
        None,
        substeps,
        max_step_rise,
        &format!("k = {stiffness}"),
    );
}

/// [`energy_only_decays`] for any lateral model (and anisotropy), named `label` in messages.
fn energy_only_decays_with(
    lateral: LateralModel,
    anisotropy: Option<AnisotropySection>,
    substeps: usize,
    max_step_rise: f64,
    label: &str,
) {
    let (mut s, p) = circle();
    s = held(s);
    s.gravity = [0.0; 3];
    s.controller.stiffness = NonNegative::of(0.0);
    s.controller.damping = NonNegative::of(0.0);
    s.controller.gravity_compensation = false;
    s.physics_substeps = Substeps::new(substeps as i64).expect("a substep count");
    s.body_wall.axial_friction = None;
    s.body_wall.lateral = lateral;
    s.body_wall.anisotropy = anisotropy;
    s.incision.motion = IncisionMotion::Step {
        at: [0.0; 3],
        displacement: [0.0, 0.003, 0.0],
        t_start: 1e-9,
    };
    let mut world = World::from_scene(&s, &p).expect("builds");
    world.step();
    let e0 = world.energy();
    let mut prev = e0;
    let mut max_rise: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for _ in 0..3000 {
        world.step();
        let e = world.energy();
        assert!(e.is_finite());
        max_rise = max_rise.max(e - prev);
        peak = peak.max(e);
        prev = e;
    }
    // Never above where it started. An explicit wall force held over the step broke this badly
    // (10 kN/m: 3.5 E0 at one substep, 1.5 E0 at two); the implicit trocar joint does not.
    assert!(
        peak <= e0 * (1.0 + 1e-6),
        "{label}: energy peaked at {peak} J > E0 = {e0} J"
    );
    // Step to step: strictly non-increasing from four substeps on (f32 slack 1e-6 of E0); at one
    // and two substeps a step may give back part of what the last took (measured ≤ 7 % and
    // ≤ 1.1 % of E0 during the first oscillation), never above E0 (asserted above).
    assert!(
        max_rise <= max_step_rise * e0,
        "{label}, {substeps} substeps: energy rose by {max_rise} J in a step (E0 = {e0})"
    );
    assert!(
        prev < 0.5 * e0,
        "{label}: energy {prev} did not decay from {e0}"
    );
}

#[test]
fn energy_only_decays_with_the_default_wall() {
    energy_only_decays(2000.0, 1, 0.1);
    energy_only_decays(2000.0, 4, 1e-6);
}

#[test]
fn energy_only_decays_with_a_stiff_wall() {
    // The top of the literature range: 10 kN/m, with the passive wrist's light damping.
    energy_only_decays(10_000.0, 1, 0.1);
    energy_only_decays(10_000.0, 2, 0.02);
    energy_only_decays(10_000.0, 4, 1e-6);
}

/// The new lateral models at one substep: a passive system never above its start energy.
#[test]
fn energy_only_decays_with_the_nonlinear_and_viscoelastic_walls() {
    // Hunt–Crossley at the Hertzian exponent: 8 N and a 4 kN/m tangent at the 3 mm step.
    let hc = LateralModel::HuntCrossley(HuntCrossley::new(5e4, 1.5, 1000.0));
    energy_only_decays_with(hc.clone(), None, 1, 0.1, "hunt-crossley");
    // QLV, linear response (a generalised Maxwell solid: exact stored energy), 3 kN/m relaxing
    // to 1.2 kN/m over 50 ms and 1 s.
    let qlv = |elastic, length| {
        LateralModel::QuasiLinearViscoelastic(QuasiLinearViscoelastic::new(
            elastic,
            3000.0,
            length,
            0.4,
            vec![[0.4, 0.05], [0.2, 1.0]],
        ))
    };
    energy_only_decays_with(qlv(ElasticResponse::Linear, None), None, 1, 0.1, "qlv");
    // Exponential response (its arms' energy is the small-deflection estimate).
    energy_only_decays_with(
        qlv(ElasticResponse::Exponential, Some(0.01)),
        None,
        1,
        0.1,
        "qlv exponential",
    );
    // Twice as stiff along the step's direction (y), on the default wall and on Hunt–Crossley.
    let along_y = Some(AnisotropySection {
        axis: [0.0, 1.0, 0.0],
        ratio: 2.0,
    });
    let linear = LateralModel::Linear(LinearSpringDamper {
        stiffness: 2000.0,
        damping: 2.0,
    });
    energy_only_decays_with(linear.clone(), along_y, 1, 0.1, "anisotropic linear");
    // The step across the stiff axis, and a softer axis along the step.
    let along_x = Some(AnisotropySection {
        axis: [1.0, 0.0, 0.0],
        ratio: 2.0,
    });
    energy_only_decays_with(
        linear.clone(),
        along_x,
        1,
        0.1,
        "anisotropic linear, across",
    );
    let soft_along_y = Some(AnisotropySection {
        axis: [0.0, 1.0, 0.0],
        ratio: 0.5,
    });
    energy_only_decays_with(linear, soft_along_y, 1, 0.1, "anisotropic linear, softer");
    // A measured-looking stiffening table: 1 kN/m at first, 6 kN/m at 4 mm.
    let table = ForceTable::from_points(
        vec![
            [0.0, 0.0],
            [0.001, 1.0],
            [0.002, 2.6],
            [0.003, 5.2],
            [0.004, 10.0],
        ],
        2.0,
    )
    .expect("a monotone table");
    energy_only_decays_with(LateralModel::Table(table), None, 1, 0.1, "table");
    energy_only_decays_with(hc, along_y, 1, 0.1, "anisotropic hunt-crossley");
}

#[test]
fn estimators_converge_on_the_incision_in_the_loop() {
    let (s, p) = circle();
    let mut world = World::from_scene(&s, &p).expect("builds");
    for _ in 0..6000 {
        world.step();
    }
    let f = s.incision.motion.position_world(6.0);
    let err = |label: &str| {
        let o = world.estimators().output(label).expect("output");
        (o.fulcrum_world.expect("estimate") - f).norm()
    };
    // Kinematic experiment at σ = 0.2°: EKF ≈ 0.1 mm, Dong20 ≈ 1–2 mm. The physics adds the
    // wall's deflection (≤ 0.1 mm here), so 1 mm and 5 mm bound them.
    assert!(err("ekf") < 1e-3, "ekf {}", err("ekf"));
    assert!(err("ekf+refined") < 1e-3);
    assert!(err("dong20") < 5e-3, "dong20 {}", err("dong20"));
}

/// Regression: a text edit once dropped the re-anchoring of the trocar joint (then moved on
/// every substep), leaving it with identity frames: it then pulled the *wrist* towards the
/// incision with hundreds of newtons and the arm collapsed. The joint holds the shaft's line at
/// the incision: one frame at the incision, the other on the shaft (at the wrist point, x along
/// the instrument), the incision on that line but for the wall's deflection.
#[test]
fn trocar_joint_holds_the_shaft_line_at_the_incision() {
    let (s, p) = circle();
    let mut world = World::from_scene(&s, &p).expect("builds");
    for _ in 0..50 {
        let r = world.step();
        let (at_incision, on_shaft) = world.trocar_frames_world().expect("trocar");
        let axis = on_shaft.rotation * Vector3::x();
        // f32 physics: 1e-5 m, 1e-3 rad.
        assert!((at_incision.translation.vector - r.truth.incision_world.coords).norm() < 1e-5);
        assert!((on_shaft.translation.vector - r.truth.wrist_world.coords).norm() < 1e-5);
        assert!(axis.angle(&r.truth.dir_world) < 1e-3);
        // The incision beside the shaft's line by the wall's deflection (≤ 1 mm here).
        let d = at_incision.translation.vector - on_shaft.translation.vector;
        let lateral = d - axis * d.dot(&axis);
        assert!(lateral.norm() < 1e-3, "{lateral:?}");
        assert!((lateral.norm() - r.body_wall_deflection).abs() < 1e-5);
    }
}

/// An anisotropic wall turns the trocar joint's frame about the shaft so that its y axis (the
/// stiff spring) lies along the wall's stiff axis, projected ⟂ to the shaft, as the shaft moves
/// round the circle; and the wall's deflection is smaller along it than across it.
#[test]
fn an_anisotropic_walls_stiff_axis_is_the_trocar_joints_y() {
    let (mut s, p) = circle();
    s.body_wall.anisotropy = Some(AnisotropySection {
        axis: [0.0, 1.0, 0.0],
        ratio: 4.0,
    });
    let mut world = World::from_scene(&s, &p).expect("builds");
    let a = Vector3::y();
    let (mut along, mut across) = (0.0f64, 0.0f64);
    for k in 0..2000 {
        let r = world.step();
        let (at_incision, on_shaft) = world.trocar_frames_world().expect("trocar");
        let dir = r.truth.dir_world.into_inner();
        let in_plane = (a - dir * a.dot(&dir)).normalize();
        let y = on_shaft.rotation * Vector3::y();
        // f32 frames: 1e-5.
        assert!(
            y.dot(&in_plane).abs() > 1.0 - 1e-5,
            "step {k}: {y:?} vs {in_plane:?}"
        );
        if k > 500 {
            let d = at_incision.translation.vector - on_shaft.translation.vector;
            let lateral = d - dir * d.dot(&dir);
            along = along.max(lateral.dot(&in_plane).abs());
            across = across.max(lateral.cross(&in_plane).norm());
        }
    }
    // The circle pushes the shaft about equally in x and y; 4× stiffer along y deflects less.
    assert!(along < 0.5 * across, "along {along}, across {across}");
}

#[test]
fn ten_simulated_minutes_without_nan_or_drift() {
    let (s, p) = circle();
    let mut world = World::from_scene(&s, &p).expect("builds");
    let steps = 600_000;
    let mut early = (0.0, 0u32);
    let mut late = (0.0, 0u32);
    for k in 0..steps {
        let r = world.step();
        assert!(
            r.truth.wrist_world.coords.iter().all(|v| v.is_finite()),
            "NaN at step {k}"
        );
        let track = (r.target_world.expect("a target") - r.truth.wrist_world).norm();
        if (4_000..6_000).contains(&k) {
            early = (early.0 + track, early.1 + 1);
        }
        if k >= steps - 2_000 {
            late = (late.0 + track, late.1 + 1);
        }
    }
    let (early, late) = (early.0 / early.1 as f64, late.0 / late.1 as f64);
    // The same revolution's tracking error after 10 minutes as after 4 s, to 10 µm: no drift.
    assert!((late - early).abs() < 1e-5, "tracking {early} → {late}");
    let f = s.incision.motion.position_world(600.0);
    let ekf = world.estimators().output("ekf").expect("ekf");
    assert!((ekf.fulcrum_world.expect("estimate") - f).norm() < 1e-3);
}
