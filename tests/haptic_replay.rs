//! A recorded hand reproduces its run exactly: `fulcrum run` writes the hand's force per step to
//! `<scene>-hand.csv` (the scripted subject's, or a live device's through its coupling); a scene
//! that replays that file gives the same per-step CSV, byte for byte, and ends on the same step.

use fulcrum_experiments::{RunOptions, RunOutputs, SummaryWindow, prepare_scene_read, run_scene};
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

/// `scenes/<file>` with its URDF path made absolute (to be written anywhere).
fn repo_scene(file: &str) -> Scene {
    let scene_path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(file);
    let mut scene = Scene::load(&scene_path).expect("loads").into_scene();
    scene.robot.urdf = scene_path
        .parent()
        .expect("dir")
        .join(&scene.robot.urdf)
        .canonicalize()
        .expect("urdf");
    scene
}

fn haptic_wall() -> Scene {
    repo_scene("haptic-wall.toml")
}

/// `scenes/haptic-live.toml` listening on a free loopback port, its live section changed by `f`.
fn haptic_live(f: impl FnOnce(&mut fulcrum_sim::agent::LiveSection)) -> Scene {
    let mut scene = repo_scene("haptic-live.toml");
    let AgentSection::Live(live) = scene.agent.as_mut().expect("a hand") else {
        panic!("haptic-live.toml has a live hand");
    };
    live.address = "127.0.0.1:0".into();
    f(live);
    scene
}

/// Replays `<dir>/a/<name>-hand.csv` (the run `a` of `scene` wrote) into `<dir>/b` and checks the
/// replay is that run: the same steps, ended as `end-of-recording`, the same per-step CSV byte for
/// byte (at least `min_bytes` of it), the same summary rows. Returns the replay's summary.
fn replay_is_the_run(
    dir: &std::path::Path,
    scene: &Scene,
    name: &str,
    a: &fulcrum_experiments::RunSummary,
    min_bytes: usize,
) -> fulcrum_experiments::RunSummary {
    let mut replayed = scene.clone();
    replayed.agent = Some(AgentSection::Replay(ReplaySection::new(
        dir.join(format!("a/{name}-hand.csv")),
    )));
    replayed.name = Some(name.into());
    let replay = dir.join("replay.toml");
    std::fs::write(&replay, toml::to_string(&replayed).expect("serialises")).expect("write");
    let b = run_scene(
        &replay,
        &RunOptions::default(),
        Some(&outputs(dir.join("b"))),
        |_, _| true,
    )
    .expect("runs");
    assert_eq!(b.steps, a.steps, "ends on the same step");
    assert_eq!(
        b.hand.as_ref().and_then(|h| h.stop).map(|s| s.name()),
        Some("end-of-recording")
    );
    let csv_a = std::fs::read(dir.join(format!("a/{name}.csv"))).expect("a");
    let csv_b = std::fs::read(dir.join(format!("b/{name}.csv"))).expect("b");
    assert!(csv_a.len() > min_bytes, "{} bytes", csv_a.len());
    assert!(
        csv_a == csv_b,
        "the replayed run differs from the recorded one"
    );
    // The summaries agree too (same steps summarised: the replay carries the phases).
    assert_eq!(a.rows, b.rows);
    assert_eq!(a.window, b.window);
    b
}

#[test]
fn replaying_the_recorded_hand_reproduces_the_run_byte_for_byte() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // The raw tip stops the subject as unsafe within ~15 s: the whole task, stop included.
    let mut scene = haptic_wall();
    scene.virtual_wall.as_mut().expect("wall").tip = "raw".into();
    let original = tmp.path().join("original.toml");
    std::fs::write(&original, toml::to_string(&scene).expect("serialises")).expect("write");
    let a = run_scene(
        &original,
        &RunOptions::default(),
        Some(&outputs(tmp.path().join("a"))),
        |_, _| true,
    )
    .expect("runs");
    let hand = a.hand.as_ref().expect("hand");
    assert_eq!(hand.stop.map(|s| s.name()), Some("unsafe"), "{hand:?}");
    // A scripted hand's slide, after its warm-up.
    assert_eq!(a.window, SummaryWindow::HandTask);

    replay_is_the_run(tmp.path(), &scene, "original", &a, 1_000_000);
}

#[test]
fn replaying_an_interrupted_run_ends_where_it_was_interrupted_byte_for_byte() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scene = haptic_wall();
    let original = tmp.path().join("original.toml");
    std::fs::write(&original, toml::to_string(&scene).expect("serialises")).expect("write");
    // Cut short after 2500 steps, as Ctrl-C does (the progress callback says stop).
    let a = run_scene(
        &original,
        &RunOptions::default(),
        Some(&outputs(tmp.path().join("a"))),
        |done, _| done < 2500,
    )
    .expect("runs");
    assert!(a.cut_short && a.steps == 2500, "{} steps", a.steps);
    let hand_csv = std::fs::read_to_string(tmp.path().join("a/original-hand.csv")).expect("hand");
    assert!(
        hand_csv.ends_with(",end\n"),
        "{:?}",
        &hand_csv[hand_csv.len() - 40..]
    );
    replay_is_the_run(tmp.path(), &scene, "original", &a, 100_000);
}

/// A device on loopback: takes the handle, reads where it is from the state reply, then moves
/// its position 4 cm down (the tip into the wall) and 2 cm sideways over 1.2 s, and lets go.
fn device(address: std::net::SocketAddr) {
    use std::time::{Duration, Instant};
    let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    s.send_to(b"1 force 0 0 0", address).expect("send");
    let mut buf = [0u8; 1024];
    let n = s.recv(&mut buf).expect("a state reply");
    let words: Vec<f64> = std::str::from_utf8(&buf[..n])
        .expect("text")
        .split_whitespace()
        .skip(3)
        .take(3)
        .map(|w| w.parse().expect("a number"))
        .collect();
    let start = Instant::now();
    let mut seq = 2u64;
    loop {
        let t = start.elapsed().as_secs_f64();
        if t > 1.2 {
            break;
        }
        let down = 0.04 * (t / 0.4).min(1.0);
        let side = 0.02 * ((t - 0.4) / 0.8).clamp(0.0, 1.0);
        let msg = format!(
            "{seq} position {} {} {}",
            words[0],
            words[1] + side,
            words[2] - down
        );
        s.send_to(msg.as_bytes(), address).expect("send");
        seq += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
    s.send_to(format!("{seq} release").as_bytes(), address)
        .expect("send");
}

#[test]
fn replaying_a_live_runs_hand_reproduces_it_byte_for_byte_and_scores_it_alike() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let scene = haptic_live(|_| {});
    let path = tmp.path().join("live.toml");
    let text = toml::to_string(&scene).expect("serialises");
    std::fs::write(&path, &text).expect("write");
    let options = RunOptions {
        duration: None,
        realtime: Some(Default::default()),
    };
    let prepared = prepare_scene_read(
        scene.clone().compile(&path).expect("valid"),
        &text,
        &options,
        Some(&outputs(tmp.path().join("a"))),
    )
    .expect("prepares");
    let address = prepared.world().live_address().expect("bound");
    let person = std::thread::spawn(move || device(address));
    let a = prepared.run(|_, _| true).expect("runs");
    person.join().expect("the device");
    let hand = a.hand.as_ref().expect("hand");
    assert_eq!(hand.stop.map(|s| s.name()), Some("released"), "{hand:?}");
    // Scored as a scripted trial is: pressed into the wall (the task's window starts at the
    // first touch), slid a distance, the unsafe criterion watched (a smooth push never trips it).
    let slid = hand.slide_distance.expect("the tip reached the wall");
    assert!(slid > 0.005, "slid {slid} m");
    let pen = a
        .rows
        .iter()
        .find(|r| r.quantity == "wall_penetration_true_m")
        .expect("a penetration row");
    assert!(pen.mean > 0.0 && pen.max > pen.mean, "{pen:?}");
    // Said so: no warm-up of its own, the window runs from the first touch.
    assert_eq!(a.window, SummaryWindow::FromFirstTouch);

    let b = replay_is_the_run(tmp.path(), &scene, "live", &a, 100_000);
    assert_eq!(
        b.hand.as_ref().and_then(|h| h.slide_distance),
        Some(slid),
        "the replay slides as far"
    );

    // The same hand in a scene without a virtual wall: no touch to wait for, every step.
    let mut no_wall = scene.clone();
    no_wall.virtual_wall = None;
    // Where the wall's clearance put the wrist (the live run's first step: the start, then).
    let csv = std::fs::read_to_string(tmp.path().join("a/live.csv")).expect("a");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let first: Vec<&str> = lines.next().expect("a step").split(',').collect();
    let at = |name: &str| -> f64 {
        let i = header.iter().position(|h| *h == name).expect(name);
        first[i].parse().expect("a number")
    };
    no_wall.start.wrist_world = Some([at("true_p_x"), at("true_p_y"), at("true_p_z")]);
    no_wall.agent = Some(AgentSection::Replay(ReplaySection::new(
        tmp.path().join("a/live-hand.csv"),
    )));
    let path = tmp.path().join("no-wall.toml");
    std::fs::write(&path, toml::to_string(&no_wall).expect("serialises")).expect("write");
    let c = run_scene(&path, &RunOptions::default(), None, |_, _| true).expect("runs");
    assert_eq!(c.window, SummaryWindow::EveryStep);
    let hand_force = c.rows.iter().find(|r| r.quantity == "hand_force_n");
    assert_eq!(hand_force.map(|r| r.samples), Some(c.steps), "{:?}", c.rows);
}

#[test]
fn a_live_run_nobody_joined_is_still_scored_from_the_first_touch() {
    // Its one step lets go (stale, nobody came within wait_first): no step of the person's ran,
    // and the summary says what its window would have been, not "after convergence".
    let tmp = tempfile::tempdir().expect("tempdir");
    let scene = haptic_live(|live| live.wait_first = fulcrum_sim::range::Timeout::of(0.01));
    let path = tmp.path().join("live.toml");
    std::fs::write(&path, toml::to_string(&scene).expect("serialises")).expect("write");
    let a = run_scene(&path, &RunOptions::default(), None, |_, _| true).expect("runs");
    assert_eq!(a.hand.and_then(|h| h.stop).map(|s| s.name()), Some("stale"));
    assert_eq!(a.window, SummaryWindow::FromFirstTouch);
    assert!(a.rows.is_empty(), "no step at the wall: {:?}", a.rows);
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
