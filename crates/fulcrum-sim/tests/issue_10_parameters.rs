//! Regression: parameters defined twice. `robot.instrument_length` and
//! `estimators.instrument_length` were never compared, so `fulcrum sweep scenes/circle.toml
//! --set robot.instrument_length=0.3` left every estimated tip at 0.4 m.

use fulcrum_sim::error_chain;
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use std::path::PathBuf;

fn circle() -> (Scene, PathBuf) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/circle.toml");
    (Scene::load(&p).expect("loads").into_scene(), p)
}

#[test]
fn a_duration_shorter_than_one_step_is_refused() {
    let (mut s, p) = circle();
    s.duration = fulcrum_sim::range::SimDuration::of(1e-4);
    let e = s.clone().compile(&p).expect_err("no step").to_string();
    assert!(
        e.contains("duration = 0.0001 s (dt = 0.001 s)") && e.contains("at least one step"),
        "{e}"
    );
}

#[test]
fn the_tips_use_the_robots_instrument_length() {
    let (mut s, p) = circle();
    s.robot.instrument_length = fulcrum_sim::range::Positive::of(0.3);
    let mut world = World::from_scene(&s, &p).expect("builds");
    assert_eq!(world.estimators().instrument_length(), 0.3);
    let r = world.step();
    // The raw tip is the measured wrist plus 0.3 m along the measured direction.
    let raw = world
        .estimators()
        .tips()
        .next()
        .and_then(|(_, t)| t)
        .expect("raw tip");
    let wrist = nalgebra::Point3::from(r.sample.p_world);
    assert!(((raw - wrist).norm() - 0.3).abs() < 1e-12);
    // …and the true tip too.
    assert!(((r.truth.tip_world - r.truth.wrist_world).norm() - 0.3).abs() < 1e-12);
}

#[test]
fn a_different_estimator_length_in_a_scene_is_an_error_naming_both_fields() {
    let (mut s, p) = circle();
    s.estimators.instrument_length = Some(0.35);
    let err = error_chain(&World::from_scene(&s, &p).err().expect("refused"));
    for needle in [
        "circle.toml",
        "estimators.instrument_length",
        "0.35",
        "robot.instrument_length = 0.4",
    ] {
        assert!(err.contains(needle), "{needle:?} missing from: {err}");
    }
    // The same length is accepted (it says nothing new).
    s.estimators.instrument_length = Some(0.4);
    World::from_scene(&s, &p).expect("the same length builds");
}
