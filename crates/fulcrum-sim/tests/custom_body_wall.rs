//! The README's "adding a model" example, compiled and checked: a wall with free play.

use fulcrum_sim::body_wall::{BodyWall, BodyWallWrench, ShaftState};
use nalgebra::{Point3, Vector3};

/// A wall that only pushes back beyond a free play `gap` (m).
pub struct FreePlay {
    /// N/m beyond the gap.
    pub stiffness: f64,
    /// Free play, m.
    pub gap: f64,
}

impl BodyWall for FreePlay {
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let d = s.lateral_offset();
        let x = d.norm();
        let f = if x > self.gap {
            -d / x * self.stiffness * (x - self.gap)
        } else {
            Vector3::zeros()
        };
        BodyWallWrench {
            force_world: f,
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        0.5 * self.stiffness * (s.lateral_offset().norm() - self.gap).max(0.0).powi(2)
    }
}

#[test]
fn free_play_pushes_only_beyond_the_gap() {
    let wall = FreePlay {
        stiffness: 1000.0,
        gap: 0.001,
    };
    let at = |x: f64| ShaftState {
        incision_world: Point3::origin(),
        incision_velocity_world: Vector3::zeros(),
        wrist_world: Point3::new(x, 0.0, 0.2),
        dir_world: -Vector3::z_axis(),
        crossing_velocity_world: Vector3::zeros(),
        angular_velocity_world: Vector3::zeros(),
    };
    assert_eq!(wall.wrench(&at(0.0005), 1e-3).force_world, Vector3::zeros());
    let f = wall.wrench(&at(0.003), 1e-3).force_world;
    assert!((f - Vector3::new(-2.0, 0.0, 0.0)).norm() < 1e-12);
    assert!((wall.stored_energy(&at(0.003)) - 0.5 * 1000.0 * 0.002f64.powi(2)).abs() < 1e-15);
}

/// The same model in a whole world, through `World::builder(..).body_wall(..)` and the one
/// driver, without touching the scene schema.
#[test]
fn free_play_drives_a_whole_run_through_the_world_builder() {
    use fulcrum_sim::run::{Flow, Observer, Runner};
    use fulcrum_sim::scene::Scene;
    use fulcrum_sim::world::{StepReport, World};
    use std::path::PathBuf;

    /// (deflection m, wall force N) of every step.
    struct Wall(Vec<(f64, f64)>);
    impl Observer<()> for Wall {
        fn step(&mut self, r: &StepReport, _w: &World) -> Result<Flow, ()> {
            self.0
                .push((r.body_wall_deflection, r.body_wall_force_world.norm()));
            Ok(Flow::Continue)
        }
    }
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/circle.toml");
    let scene = Scene::load(&path).expect("loads");
    let run = |gap: f64| {
        let mut world = World::builder(&scene, &path)
            .body_wall(Box::new(FreePlay {
                stiffness: 2000.0,
                gap,
            }))
            .build()
            .expect("builds");
        let mut obs = Wall(Vec::new());
        let outcome = Runner::for_duration(&world, 2.0)
            .run(&mut world, &mut [&mut obs])
            .expect("runs");
        assert_eq!(outcome.steps, 2000);
        assert!(obs.0.iter().all(|(d, f)| d.is_finite() && f.is_finite()));
        obs.0
    };
    // 2 mm of play: the shaft moves about inside it (its weight deflects it by ~0.1 mm about
    // the passive wrist) and the wall never pushes: the force is exactly zero on every step.
    let loose = run(0.002);
    assert!(loose.iter().all(|&(d, f)| d < 0.002 && f == 0.0));
    assert!(
        loose.iter().any(|&(d, _)| d > 1e-5),
        "the shaft never moved"
    );
    // No play: the same spring pushes back on every step once the shaft has moved.
    let tight = run(0.0);
    assert!(tight[1000..].iter().all(|&(d, f)| d > 0.0 && f > 0.0));
}
