//! Stability where a stiffness meets a time step: a spring the scene sets beyond what its
//! explicit integration can hold is refused naming the field, the value and the bound; one close
//! to it runs with a warning; a run that blows up anyway stops as diverged.

use fulcrum_sim::body_wall::{BodyWall, BodyWallWrench, ShaftState};
use fulcrum_sim::run::{Runner, StopCause};
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `scenes/<name>.toml` with its relative paths made absolute and `edit` applied to the text.
fn scene_with(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(repo().join(format!("scenes/{name}.toml")))
        .expect("reads")
        .replace(
            "\"../urdf/",
            &format!("\"{}/", repo().join("urdf").display()),
        )
        .replace(
            "\"../assets/",
            &format!("\"{}/", repo().join("assets").display()),
        );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, edit(text)).expect("writes");
    path
}

fn collider(k: &str) -> impl Fn(String) -> String {
    move |t: String| {
        t.replace(
            "collider = { stiffness = 500.0, damping = 1.0 }",
            &format!("collider = {{ stiffness = {k}, damping = 1.0 }}"),
        )
    }
}

#[test]
fn a_collider_too_stiff_for_the_time_step_is_refused_naming_its_bound() {
    // The red team's settings: at 1e6 N/m the collider pushed 52 kN on the first step and shot
    // the instrument through; at 1e9 the wrist moved at 229 m/s. Both ended as "the instrument
    // left the body", exit 0.
    let dir = tempfile::tempdir().expect("tmp");
    for k in ["1e6", "1e9"] {
        let p = scene_with(dir.path(), "haptic-vessel", collider(k));
        let e = fulcrum_sim::error_chain(&World::from_file(&p).err().expect("refused"));
        assert!(
            e.contains("fixtures[0].collider.stiffness")
                && e.contains("the instrument's tip")
                && e.contains("at most"),
            "{e}"
        );
    }
    // The shipped tissue (500 N/m) runs without a word.
    let p = scene_with(dir.path(), "haptic-vessel", |t| t);
    let world = World::from_file(&p).expect("builds");
    assert!(world.warnings().is_empty(), "{:?}", world.warnings());
}

#[test]
fn a_collider_close_to_its_bound_runs_with_a_warning() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = scene_with(dir.path(), "haptic-vessel", |t| t);
    let world = World::from_file(&p).expect("builds");
    let arm = world.arm();
    // The bound on the instrument's tip at the scene's dt (1 ms, one substep): 4 m / h², less
    // the damping's share.
    let scene = Scene::load(&p).expect("loads");
    let h = scene.dt.get() / scene.physics_substeps.get() as f64;
    // (The wrist point is fixed in the instrument's frame: any configuration gives the mass.)
    let mut pose = fulcrum_sim::arm::ArmPose::default();
    arm.pose(&vec![0.0; arm.chain.dof()], &mut pose);
    let m = fulcrum_sim::stability::tip_mass(arm, &pose);
    // The instrument of achilles.urdf: 0.09 kg, 0.0014 kg·m² about its centre 16 cm down, on a
    // 40 cm shaft: (0.0014 + 0.09 · 0.16²) / 0.4² = 0.0232 kg.
    assert!((m - 0.0232).abs() < 1e-4, "{m}");
    let bound = (4.0 * m - 2.0 * 1.0 * h) / (h * h);
    let p = scene_with(
        dir.path(),
        "haptic-vessel",
        collider(&format!("{}", 0.7 * bound)),
    );
    let world = World::from_file(&p).expect("builds");
    assert!(
        world
            .warnings()
            .iter()
            .any(|w| w.contains("fixtures[0].collider.stiffness") && w.contains("marginal")),
        "{:?}",
        world.warnings()
    );
    let p = scene_with(
        dir.path(),
        "haptic-vessel",
        collider(&format!("{}", 1.01 * bound)),
    );
    assert!(World::from_file(&p).is_err(), "just beyond the bound");
}

/// A body wall that pushes the shaft sideways with 20 kN: finite, and no arm holds it.
struct Runaway;

impl BodyWall for Runaway {
    fn wrench(&self, _s: &ShaftState, _dt: f64) -> BodyWallWrench {
        BodyWallWrench {
            force_world: Vector3::new(0.0, 2e4, 0.0),
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, _s: &ShaftState) -> f64 {
        0.0
    }
}

#[test]
fn a_run_that_blows_up_with_finite_numbers_stops_as_diverged() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = scene_with(dir.path(), "circle", |t| t);
    let scene = Scene::load(&p).expect("loads");
    let mut world = World::builder(&scene)
        .body_wall(Box::new(Runaway))
        .build()
        .expect("builds");
    let outcome = Runner::for_duration(&world, 2.0)
        .run::<()>(&mut world, &mut [])
        .expect("runs");
    // Within a few steps (20 kN on the arm's few kg: tens of m/s within 5 ms), not as a normal
    // end or "the instrument left the body".
    match outcome.stop {
        StopCause::Diverged { quantity, step, .. } => {
            assert!(quantity.contains("speed"), "{quantity}");
            assert!(step < 20, "{step}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_subject_whose_delayed_pull_pumps_energy_is_refused_and_one_close_to_it_warned() {
    // The red team's subject: 1e4 N/m with the 30 ms reaction delay (k·τ = 300 N·s/m against
    // 25 of damping on the wrist) grew to a 272 N hand force and ended as "left the body",
    // exit 0. The paper's subject (400 N/m: 12 against 25) runs without a word.
    let dir = tempfile::tempdir().expect("tmp");
    let subject = |k: &'static str| {
        move |t: String| {
            t.replace(
                "subject = { stiffness = 400.0,",
                &format!("subject = {{ stiffness = {k},"),
            )
        }
    };
    let p = scene_with(dir.path(), "haptic-wall", subject("1e4"));
    let e = fulcrum_sim::error_chain(&World::from_file(&p).err().expect("refused"));
    assert!(
        e.contains("agent.subject.stiffness") && e.contains("reaction delay"),
        "{e}"
    );
    let p = scene_with(dir.path(), "haptic-wall", subject("600.0"));
    let world = World::from_file(&p).expect("builds");
    assert!(
        world
            .warnings()
            .iter()
            .any(|w| w.contains("agent.subject.stiffness: marginal")),
        "{:?}",
        world.warnings()
    );
    let p = scene_with(dir.path(), "haptic-wall", |t| t);
    assert!(World::from_file(&p).expect("builds").warnings().is_empty());
}

#[test]
fn a_start_the_arm_reaches_only_with_the_instrument_turned_away_is_refused() {
    // The red team's start: the wrist 5 cm above the skin, 10 cm behind the incision. The
    // inverse kinematics found a pose, its instrument pointing away from the incision; the run
    // ended at its first step, "pushed in 511.8 mm", exit 0.
    let dir = tempfile::tempdir().expect("tmp");
    let p = scene_with(dir.path(), "circle", |t| {
        t.replace(
            "target = { center = [0.0, 0.0, 0.25], radius = 0.075, period = 2.0 }",
            "",
        )
        .replace(
            "[sensors]",
            "[start]\nwrist_world = [-0.1, 0.0, 0.05]\n\n[sensors]",
        )
    });
    let e = fulcrum_sim::error_chain(&World::from_file(&p).err().expect("refused"));
    assert!(
        e.contains("start.wrist_world") && e.contains("pointing at the incision"),
        "{e}"
    );
}
