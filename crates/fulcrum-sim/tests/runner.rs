//! The one driver (`fulcrum_sim::run::Runner`): it stops at the duration, when an observer asks,
//! on the interrupt flag and on an observer's error, and finishes every observer whatever ended
//! the run.

use fulcrum_sim::run::{Flow, Observer, OnStep, Runner, StopCause};
use fulcrum_sim::world::{StepReport, World};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

fn circle() -> World {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/circle.toml");
    World::from_file(&p).expect("builds")
}

/// Counts what the runner told it; fails at step `fail_at` if set.
#[derive(Default)]
struct Probe {
    started: Option<u64>,
    steps: Vec<u64>,
    finished: Option<(u64, StopCause)>,
    fail_at: Option<u64>,
}

impl Observer<String> for Probe {
    fn start(&mut self, _w: &World, planned: u64) -> Result<(), String> {
        self.started = Some(planned);
        Ok(())
    }
    fn step(&mut self, r: &StepReport, _w: &World) -> Result<Flow, String> {
        self.steps.push(r.step);
        if self.fail_at == Some(r.step) {
            return Err(format!("failed at {}", r.step));
        }
        Ok(Flow::Continue)
    }
    fn finish(&mut self, o: &fulcrum_sim::run::RunOutcome, _w: &World) -> Result<(), String> {
        self.finished = Some((o.steps, o.stop));
        Ok(())
    }
}

#[test]
fn a_run_lasts_its_duration_and_every_observer_sees_every_step_once() {
    let mut world = circle();
    let (mut a, mut b) = (Probe::default(), Probe::default());
    let runner = Runner::for_duration(&world, 0.05);
    let o = runner.run(&mut world, &mut [&mut a, &mut b]).expect("runs");
    assert_eq!(
        (o.steps, o.planned_steps, o.stop),
        (50, 50, StopCause::Completed)
    );
    assert!((o.simulated - 0.05).abs() < 1e-12);
    for p in [&a, &b] {
        assert_eq!(p.started, Some(50));
        assert_eq!(p.steps, (1..=50).collect::<Vec<_>>());
        assert_eq!(p.finished, Some((50, StopCause::Completed)));
    }
    assert_eq!(world.steps(), 50);
}

#[test]
fn an_observer_can_stop_the_run_after_a_step() {
    let mut world = circle();
    let mut probe = Probe::default();
    let mut stop = OnStep::new(|done, planned| {
        assert_eq!(planned, 100);
        done < 7
    });
    let o = Runner::for_steps(100)
        .run(&mut world, &mut [&mut probe, &mut stop])
        .expect("runs");
    assert_eq!((o.steps, o.stop), (7, StopCause::Observer));
    assert_eq!(probe.finished, Some((7, StopCause::Observer)));
}

#[test]
fn a_raised_interrupt_ends_the_run_before_the_next_step() {
    let mut world = circle();
    let flag = AtomicBool::new(true);
    let mut probe = Probe::default();
    let o = Runner::for_steps(100)
        .interrupt(&flag)
        .run(&mut world, &mut [&mut probe])
        .expect("runs");
    assert_eq!((o.steps, o.stop), (0, StopCause::Interrupted));
    assert_eq!(probe.finished, Some((0, StopCause::Interrupted)));
}

#[test]
fn an_observer_error_ends_the_run_and_the_others_are_still_finished() {
    let mut world = circle();
    let mut failing = Probe {
        fail_at: Some(3),
        ..Probe::default()
    };
    let mut other = Probe::default();
    let err = Runner::for_steps(100)
        .run(&mut world, &mut [&mut failing, &mut other])
        .expect_err("fails");
    assert_eq!(err, "failed at 3");
    assert_eq!(other.finished, Some((3, StopCause::Failed)));
    assert_eq!(failing.finished, Some((3, StopCause::Failed)));
}

/// A body wall that turns to NaN on its 100th call: the simulation diverges.
struct Poisoned {
    calls: std::sync::atomic::AtomicU32,
}

impl fulcrum_sim::body_wall::BodyWall for Poisoned {
    fn wrench(
        &self,
        _s: &fulcrum_sim::body_wall::ShaftState,
        _dt: f64,
    ) -> fulcrum_sim::body_wall::BodyWallWrench {
        let calls = 1 + self
            .calls
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let v = if calls >= 100 { f64::NAN } else { 0.0 };
        fulcrum_sim::body_wall::BodyWallWrench {
            force_world: nalgebra::Vector3::new(v, 0.0, 0.0),
            torque_world: nalgebra::Vector3::zeros(),
        }
    }
    fn stored_energy(&self, _s: &fulcrum_sim::body_wall::ShaftState) -> f64 {
        0.0
    }
}

#[test]
fn a_diverging_world_ends_the_run_naming_the_step_and_the_observers_never_see_nan() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/circle.toml");
    let scene = fulcrum_sim::scene::Scene::load(&p).expect("loads");
    let mut world = World::builder(&scene)
        .body_wall(Box::new(Poisoned {
            calls: std::sync::atomic::AtomicU32::new(0),
        }))
        .build()
        .expect("builds");
    let mut probe = Probe::default();
    let o = Runner::for_steps(1000)
        .run(&mut world, &mut [&mut probe])
        .expect("an observer error it is not");
    match o.stop {
        StopCause::Diverged { step, t, quantity } => {
            assert_eq!(step, 100);
            assert!((t - 0.1).abs() < 1e-12);
            assert_eq!(quantity, "the body-wall force");
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
    // Every step before it was observed, the diverged one was not, and the end was reported.
    assert_eq!(probe.steps, (1..=99).collect::<Vec<_>>());
    assert_eq!(o.steps, 99);
    assert!(matches!(
        probe.finished,
        Some((99, StopCause::Diverged { .. }))
    ));
}
