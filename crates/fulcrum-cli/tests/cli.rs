//! The `fulcrum` binary end to end: bad input is refused with a message naming the flag, file,
//! line or field, a non-zero exit and no panic; a stream it wrote replays to the same estimates.

use fulcrum_tests::TextCsv;
use std::path::Path;
use std::process::{Command, Output};

fn fulcrum(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args(args)
        .output()
        .expect("runs the binary")
}

/// Asserts a clean failure (exit 1 from an error, 2 from clap; 101 would be a panic) whose
/// stderr mentions every needle.
fn fails_with(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let code = out.status.code();
    assert!(
        matches!(code, Some(1) | Some(2)),
        "exit {code:?}, stderr:\n{stderr}"
    );
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks {n:?}:\n{stderr}");
    }
}

#[test]
fn negative_noise_names_the_flag_and_value() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("o");
    let out = out.to_str().expect("utf8");
    fails_with(
        &fulcrum(&[
            "experiment",
            "noise",
            "--levels-deg",
            "0.5,-1",
            "--out",
            out,
        ]),
        &["--levels-deg", "-1"],
    );
    fails_with(
        &fulcrum(&[
            "experiment",
            "moving-fulcrum",
            "--noise-std-deg",
            "-0.2",
            "--out",
            out,
        ]),
        &["--noise-std-deg", "-0.2"],
    );
    fails_with(
        &fulcrum(&["experiment", "noise", "--seeds", "0", "--out", out]),
        &["--seeds"],
    );
}

#[test]
fn buffer_below_two_names_the_file_table_and_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "[[estimators.dong]]\nbuffer_len = 1\n").expect("writes");
    let out = dir.path().join("o");
    fails_with(
        &fulcrum(&[
            "experiment",
            "noise",
            "--config",
            cfg.to_str().expect("utf8"),
            "--out",
            out.to_str().expect("utf8"),
        ]),
        &["bad.toml", "dong[0]", "buffer_len = 1"],
    );
    std::fs::write(&cfg, "[estimators.ekf]\nangle_std = 1\n").expect("writes");
    fails_with(
        &fulcrum(&[
            "estimate",
            "--input",
            "x.csv",
            "--config",
            cfg.to_str().expect("utf8"),
            "--output",
            "y.csv",
        ]),
        &["bad.toml", "angle_std"],
    );
}

#[test]
fn unwritable_output_folder_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("a-file");
    std::fs::write(&file, "").expect("writes");
    // A folder below a regular file can never be created.
    let out = file.join("out");
    let noise_into = |out: &Path| {
        fulcrum(&[
            "experiment",
            "noise",
            "--seeds",
            "1",
            "--out",
            out.to_str().expect("utf8"),
        ])
    };
    fails_with(
        &noise_into(&out),
        &[
            "--out",
            "a-file",
            "a folder that can be created and written to",
        ],
    );
    // The scene run and the scenario checks name their options too, before anything runs.
    fails_with(
        &fulcrum(&["run", CIRCLE, "--out", out.to_str().expect("utf8")]),
        &[
            "--out",
            "a-file",
            "a folder that can be created and written to",
        ],
    );
    let report = out.join("junit.xml");
    fails_with(
        &fulcrum(&["test", CIRCLE, "--junit", report.to_str().expect("utf8")]),
        &["--junit", "junit.xml", "cannot be created and written to"],
    );
    // A folder that is a file, said so (not "File exists").
    fails_with(
        &fulcrum(&[
            "test",
            CIRCLE,
            "--junit",
            file.join("j.xml").to_str().expect("utf8"),
        ]),
        &["--junit", "a-file is a file"],
    );
    fails_with(&noise_into(&file), &["--out", "a folder (this is a file)"]);
    // A report path that names a folder (a trailing slash) is refused before the runs, and no
    // folder is made for it.
    let slashed = format!("{}/new/", dir.path().display());
    fails_with(
        &fulcrum(&["test", CIRCLE, "--summary-md", &slashed]),
        &["--summary-md", "a file, not a folder"],
    );
    assert!(!dir.path().join("new").exists());
    let input = write_csv(dir.path(), "t,p_x,p_y,p_z,i_x,i_y,i_z\n0,0,0,0.25,0,0,-1\n");
    fails_with(
        &fulcrum(&[
            "estimate",
            "--input",
            &input,
            "--output",
            out.join("e.csv").to_str().expect("utf8"),
        ]),
        &["a-file"],
    );
}

#[test]
fn unknown_flag_is_refused_by_clap() {
    let out = fulcrum(&["experiment", "noise", "--sigma", "3"]);
    assert_eq!(out.status.code(), Some(2));
    fails_with(&out, &["--sigma"]);
}

fn write_csv(dir: &Path, text: &str) -> String {
    let p = dir.join("in.csv");
    std::fs::write(&p, text).expect("writes");
    p.to_str().expect("utf8").to_owned()
}

#[test]
fn malformed_csv_names_file_line_and_column_and_keeps_earlier_rows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let output = dir.path().join("est.csv");
    let output_s = output.to_str().expect("utf8");
    let input = write_csv(dir.path(), "t,p_x,p_y,i_x,i_y,i_z\n0,0,0,0,0,-1\n");
    fails_with(
        &fulcrum(&["estimate", "--input", &input, "--output", output_s]),
        &["in.csv", "`p_z`"],
    );

    let input = write_csv(
        dir.path(),
        "t,p_x,p_y,p_z,i_x,i_y,i_z\n0,0,0,0.25,0,0,-1\n0.001,0,0,0.25,0,0,-1\n0.002,0,0,0.25,zero,0,-1\n",
    );
    fails_with(
        &fulcrum(&["estimate", "--input", &input, "--output", output_s]),
        &["in.csv: line 4", "`i_x`", "\"zero\""],
    );
    // The two good rows before the bad one were written.
    assert_eq!(TextCsv::read(&output).rows.len(), 2);
}

#[test]
fn empty_and_nan_fields_are_missing_samples_not_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = write_csv(
        dir.path(),
        "t,p_x,p_y,p_z,i_x,i_y,i_z\n0,0,0,0.25,0,0,-1\n0.001,,0,0.25,0,0,-1\n0.002,0,0,0.25,NaN,0,-1\n0.003,0,0,0.25,0,0,-1\n",
    );
    let output = dir.path().join("est.csv");
    let out = fulcrum(&[
        "estimate",
        "--input",
        &input,
        "--output",
        output.to_str().expect("utf8"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("4 rows (2 used, 2 skipped)"), "{stdout}");
    assert!(
        stdout.contains("skipped 1 rows: wrist position missing or not finite (first at line 3)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("skipped 1 rows: direction missing or not finite (first at line 4)"),
        "{stdout}"
    );
    assert_eq!(TextCsv::read(&output).rows.len(), 4);
}

#[test]
fn extreme_and_disordered_rows_are_counted_by_reason_not_silently_used() {
    // A stream on the paper's circle with every kind of finite nonsense mixed in: each such row
    // is written with the estimates held and counted with its first line; the estimates stay
    // on the fulcrum.
    let dir = tempfile::tempdir().expect("tempdir");
    let stream = |nonsense: bool| {
        let mut text = String::from("t,p_x,p_y,p_z,i_x,i_y,i_z\n");
        for k in 0..4000 {
            let t = k as f64 * 1e-3;
            let phase = std::f64::consts::PI * t;
            let (x, y, z) = (0.075 * phase.cos(), 0.075 * phase.sin(), 0.25);
            let row = match k {
                1000 if nonsense => format!("{},{x},{y},{z},{},{},{}", t - 0.5, -x, -y, -z),
                1500 if nonsense => format!("{t},{x},1e300,{z},{},{},{}", -x, -y, -z),
                2000 if nonsense => format!("1e300,{x},{y},{z},{},{},{}", -x, -y, -z),
                2500 if nonsense => format!("{t},{x},{y},{z},1e-320,0,0"),
                2501 => format!(
                    "{t},{x},{y},{z},{},{},{}",
                    -x * 1e307,
                    -y * 1e307,
                    -z * 1e307
                ),
                _ => format!("{t},{x},{y},{z},{},{},{}", -x, -y, -z),
            };
            text.push_str(&row);
            text.push('\n');
        }
        text
    };
    let estimate = |name: &str, text: &str| {
        let input = dir.path().join(name);
        std::fs::write(&input, text).expect("writes");
        let output = dir.path().join(format!("est-{name}"));
        let out = fulcrum(&[
            "estimate",
            "--input",
            input.to_str().expect("utf8"),
            "--output",
            output.to_str().expect("utf8"),
        ]);
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        (stdout, output)
    };
    let (stdout, output) = estimate("nonsense.csv", &stream(true));
    // Line = row index + 2 (the header is line 1).
    for needle in [
        "4000 rows (3996 used, 4 skipped)",
        "skipped 1 rows: time earlier than the previous sample's (first at line 1002)",
        "skipped 1 rows: wrist position beyond ±1000 m (first at line 1502)",
        "skipped 1 rows: time beyond ±1e12 s (first at line 2002)",
        "skipped 1 rows: zero-length direction (first at line 2502)",
    ] {
        assert!(stdout.contains(needle), "{needle:?} not in:\n{stdout}");
    }
    // What an estimator refuses (Dong's first, ill-conditioned buffers) is the same as on the
    // clean stream: the nonsense rows were skipped before any estimator saw them.
    let (clean, _) = estimate("clean.csv", &stream(false));
    assert!(
        clean.contains("4000 rows (4000 used, 0 skipped)"),
        "{clean}"
    );
    let refusals = |s: &str| {
        s.lines()
            .filter(|l| l.contains("refused"))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(refusals(&stdout), refusals(&clean));
    let csv = TextCsv::read(&output);
    assert_eq!(csv.rows.len(), 4000);
    for col in ["ekf_x", "ekf_y", "ekf_z", "dong20_z"] {
        let v = csv.column(col);
        let last: f64 = v[v.len() - 1].parse().expect("a number");
        // Within 1 mm of the fulcrum at the origin: the paper's noise-free accuracy is far below.
        assert!(last.is_finite() && last.abs() < 1e-3, "{col} = {last}");
    }
}

#[test]
fn estimate_on_a_stream_the_experiment_wrote_reproduces_its_estimates() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("moving");
    let out_s = out.to_str().expect("utf8");
    let run = fulcrum(&[
        "experiment",
        "moving-fulcrum",
        "--seeds",
        "1",
        "--duration",
        "14",
        "--out",
        out_s,
        "--no-plots",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let trace = out.join("runs/moving-fulcrum_S00.csv");
    let sidecar = out.join("runs/moving-fulcrum_S00.toml");
    let est = dir.path().join("est.csv");
    let replay = fulcrum(&[
        "estimate",
        "--input",
        trace.to_str().expect("utf8"),
        "--config",
        sidecar.to_str().expect("utf8"),
        "--output",
        est.to_str().expect("utf8"),
    ]);
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let a = TextCsv::read(&trace);
    let b = TextCsv::read(&est);
    assert_eq!(a.rows.len(), 14_001);
    for label in ["ekf", "dong10", "dong20", "dong100", "ortmaier"] {
        for axis in ["x", "y", "z"] {
            let col = format!("{label}_{axis}");
            assert_eq!(a.column(&col), b.column(&col), "{col}");
        }
    }
    for f in ["params.toml", "summary.csv"] {
        assert!(out.join(f).is_file(), "{f}");
    }
}

#[test]
fn sweep_with_a_path_not_in_the_scene_fails_before_running_and_names_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("sweep");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/circle.toml");
    let o = fulcrum(&[
        "sweep",
        scene,
        "--set",
        "body_wall.lateral.stifness=500,1000",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    fails_with(&o, &["body_wall.lateral.stifness", "exists in the scene"]);
    assert!(!out.exists(), "nothing ran, nothing was written");
    let o = fulcrum(&["sweep", scene, "--shard", "4/3"]);
    fails_with(&o, &["--shard", "4/3"]);
}

#[test]
fn a_short_sweep_writes_its_csv_and_summary() {
    let dir = tempfile::tempdir().expect("tmp");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/circle.toml");
    let o = fulcrum(&[
        "sweep",
        scene,
        "--set",
        "sensors.wrist_noise_std_deg=0.1,0.5",
        "--seeds",
        "2",
        "--duration",
        "0.2",
        "--out",
        dir.path().to_str().expect("utf-8"),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("2 points × 2 seeds = 4 runs"), "{stdout}");
    assert!(
        stdout.contains("tip_error_m (mm, mean ± std over seeds)"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(dir.path().join("circle.csv")).expect("csv");
    assert!(csv.starts_with("run,sensors.wrist_noise_std_deg,seed_index,seed,quantity"));
    assert!(
        dir.path()
            .join("circle-sensors_wrist_noise_std_deg-tip_error.png")
            .exists()
    );
}

#[test]
fn a_flag_of_another_experiment_is_refused_by_the_parser() {
    // Each experiment is its own subcommand: clap refuses what does not apply (exit 2).
    let out = fulcrum(&["experiment", "haptic-wall", "--levels-deg", "1"]);
    fails_with(&out, &["--levels-deg"]);
    assert_eq!(out.status.code(), Some(2));
    let out = fulcrum(&["experiment", "noise", "--noise-std-deg", "0.3"]);
    fails_with(&out, &["--noise-std-deg"]);
    assert_eq!(out.status.code(), Some(2));
}

/// Regression: the moving-fulcrum experiment overwrote the EKF's σα given with `--config` with
/// the injected noise, silently.
#[test]
fn moving_fulcrum_honours_the_ekf_sigma_given_with_config() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = dir.path().join("estimators.toml");
    std::fs::write(&cfg, "[estimators.ekf]\nangle_measurement_std_deg = 1.5\n").expect("writes");
    let out_dir = dir.path().join("out");
    let out = fulcrum(&[
        "experiment",
        "moving-fulcrum",
        "--config",
        cfg.to_str().expect("utf-8"),
        "--seeds",
        "1",
        "--duration",
        "14",
        "--no-plots",
        "--out",
        out_dir.to_str().expect("utf-8"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sidecar = std::fs::read_to_string(out_dir.join("runs/moving-fulcrum_S00.toml"))
        .expect("the run's sidecar");
    assert!(
        sidecar.contains("angle_measurement_std_deg = 1.5"),
        "the EKF did not run with the configured σα:\n{sidecar}"
    );
}

const CIRCLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/circle.toml");

/// Regression (issue 11's examples): sizes and rates far beyond any use are refused up front
/// with the flag or field, in readable notation, instead of a panic, an abort or a hang.
#[test]
fn absurd_sizes_and_rates_are_refused_before_anything_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().expect("utf-8");
    let o = fulcrum(&["run", CIRCLE, "--rrd-3d-hz", "1e300", "--out", out]);
    fails_with(&o, &["--rrd-3d-hz", "1e300", "(0, 10000]"]);
    let o = fulcrum(&["sweep", CIRCLE, "--seeds", "100000000", "--out", out]);
    fails_with(&o, &["--seeds", "100000000"]);
    let o = fulcrum(&["run", CIRCLE, "--duration", "1e300", "--out", out]);
    fails_with(&o, &["--duration", "1e300"]);
    for (from, to, field) in [
        ("seed = 1", "seed = 1\ndt = 1e-300", "dt"),
        (
            "seed = 1",
            "seed = 1\nphysics_substeps = 4611686018427387904",
            "physics_substeps",
        ),
        ("seed = 1", "seed = 1\ngravity = [0.0, 0.0, nan]", "gravity"),
        (
            "stiffness = 2000.0",
            "stiffness = 1e300",
            "body_wall.lateral.stiffness",
        ),
    ] {
        let text = std::fs::read_to_string(CIRCLE).expect("reads");
        assert!(text.contains(from), "circle.toml has no {from:?}");
        let scene = dir.path().join("mutated.toml");
        std::fs::write(
            &scene,
            text.replacen(from, to, 1).replace(
                "../urdf/",
                &format!("{}/../../urdf/", env!("CARGO_MANIFEST_DIR")),
            ),
        )
        .expect("writes");
        let o = fulcrum(&["check-scene", scene.to_str().expect("utf-8")]);
        fails_with(&o, &["mutated.toml", field]);
        // No 300-digit numbers in a message.
        assert!(String::from_utf8_lossy(&o.stderr).len() < 400, "{o:?}");
    }
}

/// SIGTERM and SIGHUP (what CI runners and batch schedulers send) end a run as cleanly as
/// Ctrl-C: exit 0, every CSV row whole, the summary written.
#[test]
fn sigterm_and_sighup_end_a_run_cleanly() {
    for signal in ["-TERM", "-HUP", "-INT"] {
        let dir = tempfile::tempdir().expect("tempdir");
        let out = dir.path().to_str().expect("utf-8");
        let child = Command::new(env!("CARGO_BIN_EXE_fulcrum"))
            .args(["run", CIRCLE, "--duration", "600", "--no-rrd", "--out", out])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("starts");
        // Let it write some steps.
        let csv = dir.path().join("circle.csv");
        let started = std::time::Instant::now();
        while std::fs::metadata(&csv).map_or(0, |m| m.len()) < 200_000 {
            assert!(started.elapsed().as_secs() < 60, "no rows after 60 s");
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let killed = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .expect("kill");
        assert!(killed.success());
        let o = child.wait_with_output().expect("ends");
        assert!(
            o.status.success(),
            "{signal}: exit {:?}\n{}",
            o.status.code(),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(String::from_utf8_lossy(&o.stdout).contains("interrupted after"));
        let text = std::fs::read_to_string(&csv).expect("csv");
        assert!(text.ends_with('\n'), "{signal}: the last row was cut");
        let width = text.lines().next().map_or(0, |h| h.split(',').count());
        assert!(
            text.lines().all(|l| l.split(',').count() == width),
            "{signal}: a row of another width"
        );
        assert!(
            dir.path().join("circle-summary.csv").exists(),
            "{signal}: no summary"
        );
    }
}

/// Regression (issue 11): outputs that would be lost or land elsewhere are refused up front.
#[test]
fn outputs_that_would_be_lost_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    // `estimate --output` equal to `--input` used to truncate the input.
    let input = dir.path().join("samples.csv");
    let text = "t,p_x,p_y,p_z,i_x,i_y,i_z\n0,0,0,0.25,0,0,-1\n";
    std::fs::write(&input, text).expect("writes");
    let i = input.to_str().expect("utf-8");
    let o = fulcrum(&["estimate", "--input", i, "--output", i]);
    fails_with(&o, &["--output", "--input"]);
    assert_eq!(std::fs::read_to_string(&input).expect("input"), text);
    // `--out` at a file.
    let o = fulcrum(&["run", CIRCLE, "--out", i]);
    fails_with(&o, &["--out", "a folder"]);
    // A scene name that is a path.
    let scene = dir.path().join("named.toml");
    let circle = std::fs::read_to_string(CIRCLE).expect("reads");
    for name in ["/abs/x", "../x", "a/b", ".."] {
        std::fs::write(
            &scene,
            circle
                .replacen("seed = 1", &format!("seed = 1\nname = {name:?}"), 1)
                .replace(
                    "../urdf/",
                    &format!("{}/../../urdf/", env!("CARGO_MANIFEST_DIR")),
                ),
        )
        .expect("writes");
        let o = fulcrum(&["check-scene", scene.to_str().expect("utf-8")]);
        fails_with(&o, &["name", "a file name"]);
    }
}

/// Regression (issue 11): `--connect` to an address where nothing listens waited forever after
/// the last step. The end of the recording is bounded now: the run ends with an error naming
/// the address, and the CSV holds every step.
#[test]
fn connect_to_nothing_ends_in_bounded_time_with_the_address() {
    let dir = tempfile::tempdir().expect("tempdir");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let started = std::time::Instant::now();
    let o = fulcrum(&[
        "run",
        CIRCLE,
        "--duration",
        "0.2",
        "--connect",
        &url,
        "--out",
        dir.path().to_str().expect("utf-8"),
    ]);
    let took = started.elapsed();
    // The end of the run waits once, at most 10 s (fulcrum_record::FLUSH_TIMEOUT); the stuck
    // stream is then leaked at drop instead of joined.
    assert!(took.as_secs() < 60, "took {took:?}");
    fails_with(&o, &[&format!("127.0.0.1:{port}"), "waited at most 10 s"]);
    let csv = std::fs::read_to_string(dir.path().join("circle.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 201, "header + 200 steps");
}

#[test]
fn check_scene_on_a_live_scene_does_not_bind_its_port() {
    // Regression: check-scene opened the live hand's UDP socket, so checking the scene of a
    // running simulation failed with "address in use" (and took the port while it ran).
    let busy = std::net::UdpSocket::bind("127.0.0.1:0").expect("binds");
    let port = busy.local_addr().expect("addr").port();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(repo.join("scenes/circle.toml")).expect("reads");
    let live = format!("{text}\n[agent]\nkind = \"live\"\naddress = \"127.0.0.1:{port}\"\n")
        .replace(
            "urdf = \"../urdf/",
            &format!("urdf = \"{}/urdf/", repo.display()),
        );
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("live.toml");
    std::fs::write(&scene, live).expect("writes");
    let out = fulcrum(&["check-scene", scene.to_str().expect("utf8")]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("not opened by check-scene"));
    drop(busy);
}

#[test]
fn a_closed_or_full_stdout_loses_the_text_not_the_run() {
    // Regression: `fulcrum run … | head -1` panicked ("failed printing to stdout: Broken
    // pipe", exit 101) after the run. With stdout on a full device the printing fails the same
    // way; the run must finish, write its files and exit 0.
    let dir = tempfile::tempdir().expect("tempdir");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args([
            "run",
            repo.join("scenes/circle.toml").to_str().expect("utf8"),
            "--duration",
            "0.2",
            "--no-rrd",
            "--out",
            dir.path().to_str().expect("utf8"),
        ])
        .stdout(full)
        .output()
        .expect("runs");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        TextCsv::read(&dir.path().join("circle.csv")).rows.len(),
        200
    );
}

#[test]
fn probe_wall_names_a_negative_or_absurd_number_as_written() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/haptic-wall.toml");
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().to_str().expect("utf-8");
    // A negative value is the flag's value (clap used to suggest `-- -0.001`), refused by range.
    let o = fulcrum(&["probe-wall", scene, "--amplitude", "-0.001", "--out", out]);
    fails_with(&o, &["--amplitude = -0.001 is invalid"]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("-- -0"));
    // 1e300 printed short, not as 301 digits.
    let o = fulcrum(&["probe-wall", scene, "--hold", "1e300", "--out", out]);
    fails_with(&o, &["--hold = 1e300 is invalid"]);
    assert!(String::from_utf8_lossy(&o.stderr).len() < 400);
}
