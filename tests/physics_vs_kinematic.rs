//! With the incision fixed, stepping or breathing, the estimators in the physics loop behave as in
//! the kinematic experiment on the same circle, incision motion, noise and estimators.
//!
//! Differences that remain are physical and small: the wrist follows the circle through a
//! controller (≈ 0.2 mm tracking error), the wall deflects (≈ 0.1 mm), and the orientation noise
//! enters through the wrist joints (0.2° per potentiometer) instead of isotropically on the sphere.

use fulcrum_experiments::{KinematicSetup, Window, run_kinematic};
use fulcrum_sim::motion::IncisionMotion;
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use fulcrum_sim::{DirectionSensor, WristCircle};
use std::path::PathBuf;

fn errors(motion: &IncisionMotion, window: (f64, f64)) -> ([f64; 2], [f64; 2]) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/circle.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    scene.incision.motion = motion.clone();
    let labels = ["ekf", "dong20"];
    // Physics.
    let mut world = World::from_scene(&scene, &path).expect("builds");
    let mut sums = [0.0; 2];
    let mut n = 0.0;
    let steps = (window.1 / scene.dt.get()).round() as u64;
    for _ in 0..steps {
        let r = world.step();
        if r.t >= window.0 {
            for (s, l) in sums.iter_mut().zip(labels) {
                let f = world
                    .estimators()
                    .output(l)
                    .and_then(|o| o.fulcrum_world)
                    .expect("estimate");
                *s += (f - r.truth.incision_world).norm();
            }
            n += 1.0;
        }
    }
    let physics = sums.map(|s| s / n);
    // Kinematics.
    let setup = KinematicSetup {
        wrist: WristCircle::default(),
        incision: motion.clone(),
        sensor: DirectionSensor {
            noise_std: scene.sensors.wrist_noise_std_deg.get().to_radians(),
            ..DirectionSensor::default()
        },
        estimators: scene.estimators.clone(),
        duration: window.1,
        dt: scene.dt,
    };
    let out = run_kinematic(
        &setup,
        scene.seed,
        &[Window::new("w", window.0, window.1)],
        0,
        None,
    )
    .expect("runs");
    let kinematic = labels.map(|l| {
        let j = out.labels.iter().position(|x| x == l).expect("label");
        out.stats[0][j].mean
    });
    (physics, kinematic)
}

#[test]
fn estimators_in_the_physics_loop_match_the_kinematic_experiment() {
    // Measured (mean error over 6–10 s, mm, physics vs kinematic): fixed EKF 0.21 vs 0.11,
    // Dong20 1.13 vs 1.67; 1 cm step at 4 s EKF 0.17 vs 0.11, Dong20 1.11 vs 1.72; breathing ±3 mm
    // EKF 1.97 vs 1.98, Dong20 1.20 vs 1.85. Agreement within 0.2 mm (the tracking and wall
    // deflection the physics adds) plus half the kinematic error (a different noise path).
    let mut ekf = Vec::new();
    for motion in [
        IncisionMotion::Fixed { at: [0.0; 3] },
        IncisionMotion::Step {
            at: [0.0; 3],
            displacement: [0.01, 0.0, 0.0],
            t_start: 4.0,
        },
        IncisionMotion::Breathing {
            at: [0.0; 3],
            amplitude: 0.003,
            period: 4.0,
            direction: [0.0, 0.0, 1.0],
        },
    ] {
        let (physics, kinematic) = errors(&motion, (6.0, 10.0));
        for (label, (p, k)) in ["ekf", "dong20"].iter().zip(physics.iter().zip(&kinematic)) {
            assert!(
                (p - k).abs() <= 0.2e-3 + 0.5 * k,
                "{motion:?} {label}: physics {p} vs kinematic {k}"
            );
        }
        ekf.push((physics[0], kinematic[0]));
    }
    // And the same pattern: breathing costs the EKF an order of magnitude in both worlds.
    assert!(
        ekf[2].0 > 5.0 * ekf[0].0 && ekf[2].1 > 5.0 * ekf[0].1,
        "{ekf:?}"
    );
}
