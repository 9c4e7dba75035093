//! The one rule of every file the tool writes (`writers::sink`), through the binary: a report
//! never replaces an input of its command, a device or a FIFO is written through and stays what
//! it is, a symlink is followed (the link stays), and an interrupted `--save-baseline` writes
//! nothing. Devices and FIFOs are made in a temp folder, never the machine's own `/dev` nodes.

use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fulcrum(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args(args)
        .output()
        .expect("runs the binary")
}

fn text(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

mod common;

/// A circle scene `duration` s long with one loose expectation, so that `fulcrum test` runs it
/// quickly.
fn scene(dir: &Path, name: &str, duration: f64) -> PathBuf {
    common::scene(
        dir,
        name,
        duration,
        0.2,
        "[[expect]]\nquantity = \"fulcrum_error\"\nestimator = \"ekf\"\nbelow = 1.0\n",
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

#[test]
fn a_report_never_replaces_the_scene_under_test_or_the_baseline_being_read() {
    let dir = tempfile::tempdir().expect("tmp");
    let sc = scene(dir.path(), "short", 0.5);
    let before = std::fs::read(&sc).expect("reads");
    for flag in ["--junit", "--summary-md", "--save-baseline"] {
        let o = fulcrum(&["test", s(&sc), flag, s(&sc)]);
        assert_eq!(o.status.code(), Some(1), "{flag}: {}", text(&o));
        assert!(
            text(&o).contains("an input of this command") && text(&o).contains("short.toml"),
            "{flag}: {}",
            text(&o)
        );
        assert_eq!(
            std::fs::read(&sc).expect("reads"),
            before,
            "{flag} wrote over the scene"
        );
    }
    // The baseline being read, through a hard link of another name: the same file.
    let baseline = dir.path().join("baseline.csv");
    let o = fulcrum(&["test", s(&sc), "--save-baseline", s(&baseline)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let link = dir.path().join("same-baseline.csv");
    std::fs::hard_link(&baseline, &link).expect("hard link");
    let saved = std::fs::read(&baseline).expect("reads");
    let o = fulcrum(&[
        "test",
        s(&sc),
        "--baseline",
        s(&baseline),
        "--junit",
        s(&link),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("an input of this command"),
        "{}",
        text(&o)
    );
    assert_eq!(std::fs::read(&baseline).expect("reads"), saved);
}

#[test]
fn fit_wall_does_not_write_over_its_own_record() {
    let dir = tempfile::tempdir().expect("tmp");
    let rows: String = (0..200)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let d = 0.005 * (t * 10.0).sin();
            format!("{t},{d},{}\n", 2000.0 * d)
        })
        .collect();
    let record = dir.path().join("fit-wall.csv");
    std::fs::write(&record, format!("t,deflection,force\n{rows}")).expect("writes");
    let before = std::fs::read(&record).expect("reads");
    let o = fulcrum(&["fit-wall", s(&record), "--out", s(dir.path()), "--no-plot"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("an input of this command"),
        "{}",
        text(&o)
    );
    assert_eq!(std::fs::read(&record).expect("reads"), before);
    // Elsewhere it fits (the same record, another folder).
    let out = dir.path().join("fits");
    let o = fulcrum(&["fit-wall", s(&record), "--out", s(&out), "--no-plot"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // fit-wall.toml is one valid TOML file: the best fit's [body_wall], the others as comments;
    // a sweep takes it whole as a wall file.
    let fitted = out.join("fit-wall.toml");
    let table: toml::Table = std::fs::read_to_string(&fitted)
        .expect("reads")
        .parse()
        .expect("one valid TOML file");
    assert_eq!(table.keys().collect::<Vec<_>>(), ["body_wall"]);
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/circle.toml");
    let o = fulcrum(&[
        "sweep",
        s(&scene),
        "--set-file",
        &format!("body_wall={}", fitted.display()),
        "--duration",
        "0.2",
        "--out",
        s(&dir.path().join("sweep")),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}

#[test]
fn a_fifo_is_written_through_and_stays_a_fifo_and_a_symlink_is_followed() {
    let dir = tempfile::tempdir().expect("tmp");
    let sc = scene(dir.path(), "short", 0.5);
    let fifo = dir.path().join("report.fifo");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    // Without a reader: an error that says so, not a hang and not a file in its place.
    let o = fulcrum(&["test", s(&sc), "--junit", s(&fifo)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("a FIFO that nobody reads"),
        "{}",
        text(&o)
    );
    assert!(
        std::fs::metadata(&fifo)
            .expect("there")
            .file_type()
            .is_fifo()
    );
    // With a reader: the report goes through the pipe.
    let reader_path = fifo.clone();
    let reader = std::thread::spawn(move || std::fs::read_to_string(reader_path).expect("reads"));
    // The reader opens first (the writer refuses a FIFO nobody reads): wait until it blocks.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let o = fulcrum(&["test", s(&sc), "--junit", s(&fifo)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let xml = reader.join().expect("reader");
    assert!(
        xml.starts_with("<?xml") && xml.contains("<testsuite"),
        "{xml}"
    );
    assert!(
        std::fs::metadata(&fifo)
            .expect("there")
            .file_type()
            .is_fifo()
    );

    // A symlink: its target is written, the link stays a link.
    let target = dir.path().join("real.md");
    std::fs::write(&target, "old").expect("writes");
    let link = dir.path().join("summary.md");
    std::os::unix::fs::symlink(&target, &link).expect("symlink");
    let o = fulcrum(&["test", s(&sc), "--summary-md", s(&link)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        std::fs::symlink_metadata(&link)
            .expect("there")
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(&target)
            .expect("reads")
            .contains('|')
    );
    // A dangling one is refused.
    let dangling = dir.path().join("dangling.md");
    std::os::unix::fs::symlink(dir.path().join("nowhere/x.md"), &dangling).expect("symlink");
    let o = fulcrum(&["test", s(&sc), "--summary-md", s(&dangling)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("a symlink to nothing"), "{}", text(&o));
}

#[test]
fn a_character_device_is_written_through_never_replaced() {
    // A device node of our own (the null device's numbers), in a temp folder: making one needs
    // root (CI runs as root); elsewhere the FIFO test covers the write-through path.
    let dir = tempfile::tempdir().expect("tmp");
    let dev = dir.path().join("null");
    let made = Command::new("mknod")
        .arg(&dev)
        .args(["c", "1", "3"])
        .status()
        .expect("mknod");
    if !made.success() {
        eprintln!("mknod not permitted here (not root): the character-device case is not run");
        return;
    }
    let sc = scene(dir.path(), "short", 0.5);
    for flag in ["--junit", "--summary-md", "--save-baseline"] {
        let o = fulcrum(&["test", s(&sc), flag, s(&dev)]);
        assert_eq!(o.status.code(), Some(0), "{flag}: {}", text(&o));
        assert!(
            std::fs::metadata(&dev)
                .expect("there")
                .file_type()
                .is_char_device(),
            "{flag} replaced the device with a file"
        );
    }
}

#[test]
fn an_interrupted_save_baseline_writes_nothing_and_keeps_the_old_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let long = scene(dir.path(), "long", 600.0);
    let baseline = dir.path().join("baseline.csv");
    std::fs::write(&baseline, "old baseline\n").expect("writes");
    let kept = dir.path().join("kept");
    let child = Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args([
            "test",
            s(&long),
            "--save-baseline",
            s(&baseline),
            "--out",
            s(&kept),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starts");
    let csv = kept.join("long/long.csv");
    let started = std::time::Instant::now();
    while std::fs::metadata(&csv).map_or(0, |m| m.len()) < 100_000 {
        assert!(started.elapsed().as_secs() < 60, "no rows after 60 s");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let o = child.wait_with_output().expect("ends");
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    assert!(
        text(&o).contains("not written: the run was interrupted"),
        "{}",
        text(&o)
    );
    assert_eq!(
        std::fs::read_to_string(&baseline).expect("reads"),
        "old baseline\n"
    );
}

#[test]
fn a_run_does_not_truncate_the_hand_recording_it_replays() {
    let dir = tempfile::tempdir().expect("tmp");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scripted = root.join("scenes/haptic-wall.toml");
    let o = fulcrum(&[
        "run",
        s(&scripted),
        "--duration",
        "0.5",
        "--no-rrd",
        "--out",
        s(dir.path()),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let recording = dir.path().join("haptic-wall-hand.csv");
    let before = std::fs::read(&recording).expect("the hand's recording");
    // The same scene replaying that recording, named so that its own hand CSV is that file.
    let mut v: toml::Table = std::fs::read_to_string(&scripted)
        .expect("reads")
        .parse()
        .expect("toml");
    v.remove("expect");
    v.remove("name");
    v["robot"]["urdf"] = toml::Value::String(root.join("urdf/achilles.urdf").display().to_string());
    let mut agent = toml::Table::new();
    agent.insert("kind".into(), "replay".into());
    agent.insert("file".into(), "haptic-wall-hand.csv".into());
    v.insert("agent".into(), toml::Value::Table(agent));
    let replay = dir.path().join("haptic-wall.toml");
    std::fs::write(&replay, toml::to_string(&v).expect("toml")).expect("writes");
    let o = fulcrum(&[
        "run",
        s(&replay),
        "--duration",
        "0.5",
        "--no-rrd",
        "--out",
        s(dir.path()),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("an input of this command"),
        "{}",
        text(&o)
    );
    assert_eq!(
        std::fs::read(&recording).expect("reads"),
        before,
        "the recording was cut"
    );
}
