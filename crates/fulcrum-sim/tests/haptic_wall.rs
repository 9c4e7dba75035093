//! The virtual wall in the loop, against a hand computation (the live hand: `live.rs`).

use fulcrum_sim::arm::ArmPose;
use fulcrum_sim::range::NonNegative;
use fulcrum_sim::scene::{AgentSection, Scene};
use fulcrum_sim::world::World;
use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

#[test]
fn wall_force_lever_and_joint_torques_match_a_hand_computation() {
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    // The wall alone: no hand, no damping, no gravity compensation, noiseless sensors; the
    // wrist placed so that the tilted instrument's tip is ≈ 4.9 mm inside the wall.
    scene.agent = None;
    scene.controller.damping = NonNegative::of(0.0);
    scene.controller.gravity_compensation = false;
    scene.sensors.wrist_noise_std_deg = NonNegative::of(0.0);
    scene.start.wrist_world = Some([0.0, -0.1, 0.3]);
    let mut world = World::from_scene(&scene, &path).expect("world");
    let r1 = world.step();
    assert_eq!(
        r1.torques, [0.0; 3],
        "no tip estimate before the first sample"
    );
    // The state the controller of step 2 sees.
    let bank = world.estimators();
    let tip = bank
        .tip(bank.tip_selector("ekf+refined").expect("label"))
        .expect("tip");
    let fulcrum = bank
        .output("ekf+refined")
        .expect("label")
        .fulcrum_world
        .expect("f");
    let q = world.measured_joint_positions().to_vec();
    let arm = world.arm().clone();
    let r2 = world.step();
    let wall = r2.wall.expect("wall");

    // Wall: 2000 N/m along +z at the estimated depth below z = −0.075.
    let depth = -0.075 - tip.z;
    assert!(depth > 0.004 && depth < 0.006, "{depth}");
    assert!((wall.estimated_penetration.expect("depth") - depth).abs() < 1e-12);
    let f_tip = Vector3::new(0.0, 0.0, 2000.0 * depth);
    assert!((wall.tip_force_world - f_tip).norm() < 1e-9);

    // Lever about the fulcrum estimate, from the measured wrist: axial part kept, lateral part
    // reversed and scaled by (L − d)/d.
    let mut fk = ArmPose::default();
    let (p, _) = arm.wrist_and_direction(&q, &mut fk);
    let d = (fulcrum - p).norm();
    let u = (fulcrum - p) / d;
    let axial = u * f_tip.dot(&u);
    let f_wrist = axial - (f_tip - axial) * ((0.4 - d) / d);
    assert!(
        (wall.haptic_force_world - f_wrist).norm() < 1e-9,
        "{} vs {}",
        wall.haptic_force_world,
        f_wrist
    );

    // τ = Jᵀ F with J by central differences of the wrist position in the actuated joints.
    let mut jac = Matrix3::zeros();
    for (c, &k) in arm.actuated.iter().enumerate() {
        let h = 1e-6;
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[k] += h;
        qm[k] -= h;
        let (wp, _) = arm.wrist_and_direction(&qp, &mut fk);
        let (wm, _) = arm.wrist_and_direction(&qm, &mut fk);
        jac.set_column(c, &((wp - wm) / (2.0 * h)));
    }
    let tau = jac.transpose() * f_wrist;
    for c in 0..3 {
        assert!(
            (r2.torques[c] - tau[c]).abs() < 1e-6 * (1.0 + tau[c].abs()),
            "joint {c}: {} vs {}",
            r2.torques[c],
            tau[c]
        );
    }
    assert!(!r2.torque_limited);
}

#[test]
fn scene_errors_name_the_wall_fields() {
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    scene.virtual_wall.as_mut().expect("wall").tip = "kalman".into();
    let e = World::from_scene(&scene, &path)
        .err()
        .expect("unknown tip")
        .to_string();
    assert!(
        e.contains("virtual_wall.tip") && e.contains("kalman"),
        "{e}"
    );
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    scene.virtual_wall = None;
    let e = World::from_scene(&scene, &path)
        .err()
        .expect("no wall")
        .to_string();
    assert!(e.contains("agent.kind"), "{e}");
    // The subject's values are checked once, where the hand is built, with the field's name.
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    if let Some(AgentSection::Scripted(scripted)) = scene.agent.as_mut() {
        scripted.subject.stiffness = 0.0;
    }
    let e = World::from_scene(&scene, &path)
        .err()
        .expect("no stiffness")
        .to_string();
    assert!(e.contains("agent.subject.stiffness = 0"), "{e}");
}
