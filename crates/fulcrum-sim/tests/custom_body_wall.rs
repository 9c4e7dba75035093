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
        let mut world = World::builder(&scene)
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
    // 2 mm of play: nothing holds the shaft inside it, so the weight and the circle carry it
    // across the play (2.6 mm at most) until the spring beyond pushes back (1.3 N at most). The
    // force is exactly zero whenever the shaft is inside the play. (Before the trocar joint's
    // zero spring was made a zero force, rapier's force-based motor with zero stiffness and
    // damping was a rigid velocity lock: a model without an implicit part held the shaft still,
    // and this run never left the play.)
    let loose = run(0.002);
    assert!(loose.iter().all(|&(d, f)| d >= 0.002 || f == 0.0));
    assert!(
        loose.iter().any(|&(d, f)| d > 0.002 && f > 0.0),
        "never beyond the play"
    );
    assert!(
        loose.iter().all(|&(d, _)| d < 0.005),
        "the spring did not hold it"
    );
    // No play: the same spring pushes back on every step once the shaft has moved.
    let tight = run(0.0);
    assert!(tight[1000..].iter().all(|&(d, f)| d > 0.0 && f > 0.0));
}

/// The golden run of the README's FreePlay wall (0.1 mm of play, 2000 N/m: the shaft, which the weight deflects by up to 0.16 mm, is inside it part of the time) in the circle
/// scene: every 10th step of 2 s, the true tip, the deflection and the wall's force. The Python
/// package's test runs the same wall written in Python against this file (`FULCRUM_BLESS=1`
/// rewrites it). Exact here: same code, same machine, same numbers.
#[test]
fn free_play_run_matches_its_golden_file() {
    use fulcrum_sim::run::{Flow, Observer, Runner};
    use fulcrum_sim::scene::Scene;
    use fulcrum_sim::world::{StepReport, World};
    use std::fmt::Write;
    use std::path::PathBuf;

    struct Rows(String);
    impl Observer<()> for Rows {
        fn step(&mut self, r: &StepReport, _w: &World) -> Result<Flow, ()> {
            if r.step.is_multiple_of(10) {
                let tip = r.truth.tip_world;
                let f = r.body_wall_force_world;
                let _ = writeln!(
                    self.0,
                    "{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
                    r.t, tip.x, tip.y, tip.z, r.body_wall_deflection, f.x, f.y, f.z
                );
            }
            Ok(Flow::Continue)
        }
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("../../scenes/circle.toml");
    let scene = Scene::load(&path).expect("loads");
    let mut world = World::builder(&scene)
        .body_wall(Box::new(FreePlay {
            stiffness: 2000.0,
            gap: 0.0001,
        }))
        .build()
        .expect("builds");
    let mut rows = Rows("t,tip_x,tip_y,tip_z,deflection,force_x,force_y,force_z\n".into());
    Runner::for_duration(&world, 2.0)
        .run(&mut world, &mut [&mut rows])
        .expect("runs");
    let golden = root.join("tests/golden/free-play-circle.csv");
    if std::env::var_os("FULCRUM_BLESS").is_some() {
        std::fs::write(&golden, &rows.0).expect("writes the golden file");
    }
    let expected = std::fs::read_to_string(&golden)
        .unwrap_or_else(|e| panic!("{}: {e} (FULCRUM_BLESS=1 writes it)", golden.display()));
    assert!(
        rows.0 == expected,
        "the FreePlay run differs from {}",
        golden.display()
    );
    // The wall did push (the run exercises the model, not only the free play).
    assert!(rows.0.lines().skip(1).any(|l| {
        l.split(',')
            .nth(5)
            .is_some_and(|f| f != "0.0" && f != "-0.0")
    }));
}
