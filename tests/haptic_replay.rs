//! A recorded hand reproduces its run exactly: `fulcrum run` writes the scripted subject's
//! force per step to `<scene>-hand.csv`; a scene that replays that file gives the same per-step
//! CSV, byte for byte, and ends on the same step.

use fulcrum_experiments::{RunOptions, RunOutputs, run_scene};
use fulcrum_record::RecordOptions;
use fulcrum_sim::scene::{AgentSection, ReplaySection, Scene};
use std::path::PathBuf;

fn outputs(dir: PathBuf) -> RunOutputs {
    RunOutputs {
        dir,
        csv: true,
        rrd: None,
        record: RecordOptions::default(),
    }
}

/// `scenes/haptic-wall.toml` with its URDF path made absolute (to be written anywhere).
fn haptic_wall() -> Scene {
    let scene_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/haptic-wall.toml");
    let mut scene = Scene::load(&scene_path).expect("loads");
    scene.robot.urdf = scene_path
        .parent()
        .expect("dir")
        .join(&scene.robot.urdf)
        .canonicalize()
        .expect("urdf");
    scene
}

#[test]
fn replaying_the_recorded_hand_reproduces_the_run_byte_for_byte() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // The raw tip stops the subject as unsafe within ~15 s: the whole task, stop included.
    let mut scene = haptic_wall();
    scene.virtual_wall.as_mut().expect("wall").tip = "raw".into();
    let write = |name: &str, s: &Scene| {
        let p = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&p, toml::to_string(s).expect("serialises")).expect("write");
        p
    };
    let original = write("original", &scene);
    let a = run_scene(
        &original,
        &RunOptions::default(),
        Some(&outputs(tmp.path().join("a"))),
        |_, _| true,
    )
    .expect("runs");
    let hand = a.hand.as_ref().expect("hand");
    assert_eq!(hand.stop.map(|s| s.name()), Some("unsafe"), "{hand:?}");

    scene.agent = Some(AgentSection::Replay(ReplaySection::new(
        tmp.path().join("a/original-hand.csv"),
    )));
    scene.name = Some("original".into());
    let replay = write("replay", &scene);
    let b = run_scene(
        &replay,
        &RunOptions::default(),
        Some(&outputs(tmp.path().join("b"))),
        |_, _| true,
    )
    .expect("runs");
    assert_eq!(b.steps, a.steps, "ends on the same step");
    assert_eq!(
        b.hand.as_ref().and_then(|h| h.stop).map(|s| s.name()),
        Some("end-of-recording")
    );
    let csv_a = std::fs::read(tmp.path().join("a/original.csv")).expect("a");
    let csv_b = std::fs::read(tmp.path().join("b/original.csv")).expect("b");
    assert!(csv_a.len() > 1_000_000, "{} bytes", csv_a.len());
    assert!(
        csv_a == csv_b,
        "the replayed run differs from the recorded one"
    );
    // The summaries agree too (same steps summarised: the replay carries the phases).
    assert_eq!(a.rows, b.rows);
}

#[test]
fn a_missing_or_bad_recording_is_named_with_the_scene_and_agent_file() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let mut scene = haptic_wall();
    let p = tmp.path().join("replay.toml");
    for (file, contents, why) in [
        ("missing.csv", None, "missing.csv"),
        (
            "bad.csv",
            Some("t,force_x,force_y,force_z\n0,1,0,0\n0.001,nan,0,0\n"),
            "bad.csv:3: force_x",
        ),
    ] {
        if let Some(c) = contents {
            std::fs::write(tmp.path().join(file), c).expect("writes");
        }
        scene.agent = Some(AgentSection::Replay(ReplaySection::new(file)));
        std::fs::write(&p, toml::to_string(&scene).expect("serialises")).expect("write");
        let e = match fulcrum_sim::world::World::from_file(&p) {
            Ok(_) => panic!("{file} accepted"),
            Err(e) => fulcrum_sim::error_chain(&e),
        };
        assert!(
            e.contains(&format!("replay.toml: agent.file = \"{file}\"")) && e.contains(why),
            "{e}"
        );
    }
}
