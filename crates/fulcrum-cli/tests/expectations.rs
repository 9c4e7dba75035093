//! `[[expect]]` through the binary: `fulcrum run` exits 0 when every expectation passes, 3 when
//! one fails (the value in the table and the message), 1 for an expectation that names an
//! unknown quantity or estimator, 4 when interrupted before they were checked; `fulcrum test`
//! writes JUnit XML, Markdown and baselines and exits 3 on a regression against a baseline.

use std::path::Path;
use std::process::{Command, Output};

fn fulcrum(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args(args)
        .output()
        .expect("runs the binary")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

mod common;
use common::scene;

const EKF_BELOW: &str = "[[expect]]\nquantity = \"fulcrum_error\"\nestimator = \"ekf\"\nbelow = ";

#[test]
fn run_exits_0_when_expectations_pass_and_3_with_the_value_when_one_fails() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("out");
    let out = out.to_str().expect("utf-8");
    let pass = scene(dir.path(), "pass", 2.0, 0.2, &format!("{EKF_BELOW}0.01\n"));
    let o = fulcrum(&[
        "run",
        pass.to_str().expect("utf-8"),
        "--no-rrd",
        "--out",
        out,
    ]);
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(stdout.contains("all 1 expectations passed"), "{stdout}");
    assert!(
        stdout.contains("pass     mean fulcrum_error_m of ekf"),
        "{stdout}"
    );

    let fail = scene(
        dir.path(),
        "fail",
        2.0,
        0.2,
        &format!("{EKF_BELOW}1e-6\n\n[[expect]]\nquantity = \"invalid_samples\"\nbelow = 1\n"),
    );
    let o = fulcrum(&[
        "run",
        fail.to_str().expect("utf-8"),
        "--no-rrd",
        "--out",
        out,
    ]);
    let (stdout, stderr) = text(&o);
    assert_eq!(
        o.status.code(),
        Some(3),
        "a failed expectation has its own exit code: {stderr}"
    );
    assert!(
        stderr.contains("fail: 1 of 2 expectations failed"),
        "{stderr}"
    );
    assert!(
        !stderr.contains("error:"),
        "not reported as an error: {stderr}"
    );
    let line = stdout
        .lines()
        .find(|l| l.starts_with("FAIL"))
        .unwrap_or_else(|| panic!("no FAIL line:\n{stdout}"));
    // The value, the bound and the negative margin, in mm.
    assert!(
        line.contains(" mm") && line.contains("< 0.001 mm") && line.contains(" -"),
        "{line}"
    );
    assert!(stdout.contains("pass     invalid_samples"), "{stdout}");
    // The run's files are written all the same.
    let csv = dir.path().join("out/fail.csv");
    assert_eq!(
        std::fs::read_to_string(csv).expect("csv").lines().count(),
        2001
    );
    assert!(dir.path().join("out/fail-summary.csv").exists());

    // --duration makes it another run: not checked, exit 0, said so.
    let o = fulcrum(&[
        "run",
        fail.to_str().expect("utf-8"),
        "--duration",
        "0.5",
        "--no-rrd",
        "--out",
        out,
    ]);
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(
        stdout.contains("expectations not checked: --duration"),
        "{stdout}"
    );
}

#[test]
fn an_unknown_quantity_or_estimator_is_an_error_naming_it_before_the_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("out");
    let cases = [
        (
            "[[expect]]\nquantity = \"fulcrum_eror\"\nestimator = \"ekf\"\nbelow = 0.1\n",
            vec![
                "expect[0].quantity = \"fulcrum_eror\"",
                "fulcrum_error_m",
                "tip_error_m",
            ],
        ),
        (
            &format!(
                "{EKF_BELOW}0.1\n[[expect]]\nquantity = \"tip_error\"\nestimator = \"dong10\"\n"
            ),
            vec!["expect[1].estimator = \"dong10\"", "dong20+refined"],
        ),
        (
            "[[expect]]\nquantity = \"wall_penetration_true\"\nbelow = 0.1\n",
            vec!["expect[0].quantity", "needs a [virtual_wall]"],
        ),
        (
            "[[expect]]\nquantity = \"body_wall_force\"\nstatistic = \"median\"\n",
            vec!["statistic", "median"],
        ),
        (
            "[[expect]]\nquantity = \"body_wall_force\"\nbelow = nan\n",
            vec!["expect[0].below = NaN"],
        ),
        (
            "[[expect]]\nquantity = \"body_wall_force\"\nbelwo = 1.0\n",
            vec!["belwo"],
        ),
    ];
    for (expect, needles) in cases {
        let p = scene(dir.path(), "bad", 600.0, 0.2, expect);
        let p = p.to_str().expect("utf-8");
        for args in [
            vec!["run", p, "--no-rrd", "--out", out.to_str().expect("utf-8")],
            vec!["check-scene", p],
            vec!["test", p],
        ] {
            let started = std::time::Instant::now();
            let o = fulcrum(&args);
            let (_, stderr) = text(&o);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
            for n in &needles {
                assert!(
                    stderr.contains(n),
                    "{args:?}: stderr lacks {n:?}:\n{stderr}"
                );
            }
            // Refused before the 600 s run, not after it.
            assert!(started.elapsed().as_secs() < 30, "{args:?}");
        }
    }
}

#[test]
fn fulcrum_test_reports_junit_and_markdown_and_a_baseline_catches_a_regression() {
    let dir = tempfile::tempdir().expect("tmp");
    let scenes = dir.path().join("scenes");
    std::fs::create_dir_all(&scenes).expect("mkdir");
    let both = format!(
        "{EKF_BELOW}0.01\n\n[[expect]]\nquantity = \"fulcrum_error\"\nestimator = \"dong20\"\n"
    );
    scene(&scenes, "good", 2.0, 0.2, &both);
    let bad = scene(&scenes, "bad", 2.0, 0.2, &format!("{EKF_BELOW}1e-6\n"));
    let s = scenes.to_str().expect("utf-8");
    let junit = dir.path().join("reports/junit.xml");
    let md = dir.path().join("reports/summary.md");
    let o = fulcrum(&[
        "test",
        s,
        "--junit",
        junit.to_str().expect("utf-8"),
        "--summary-md",
        md.to_str().expect("utf-8"),
    ]);
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(stderr.contains("1 of 3 expectations failed"), "{stderr}");
    assert!(
        stdout.contains("2 scenes, 3 expectations: 2 passed, 1 failed, 0 errors, 0 skipped"),
        "{stdout}"
    );
    let xml = std::fs::read_to_string(&junit).expect("junit");
    assert!(
        xml.contains(r#"<testsuites name="fulcrum test" tests="3" failures="1" errors="0""#),
        "{xml}"
    );
    assert!(
        xml.contains(r#"<testsuite name="bad" tests="1" failures="1""#),
        "{xml}"
    );
    assert!(
        xml.contains(r#"<failure message="mean fulcrum_error_m of ekf = "#),
        "{xml}"
    );
    let markdown = std::fs::read_to_string(&md).expect("md");
    assert!(
        markdown.contains("2 of 3 expectations passed"),
        "{markdown}"
    );
    assert!(
        markdown.contains("| ❌ | bad | mean fulcrum_error_m of ekf |"),
        "{markdown}"
    );

    // A baseline of the passing scenes; the same run is within it; more noise regresses.
    std::fs::remove_file(&bad).expect("rm");
    let base = dir.path().join("baseline.csv");
    let b = base.to_str().expect("utf-8");
    let o = fulcrum(&["test", s, "--save-baseline", b]);
    assert_eq!(o.status.code(), Some(0), "{:?}", text(&o));
    let o = fulcrum(&["test", s, "--baseline", b, "--tolerance", "0"]);
    let (stdout, _) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("every value within it"), "{stdout}");
    scene(&scenes, "good", 2.0, 0.6, &both);
    let o = fulcrum(&["test", s, "--baseline", b, "--tolerance", "10%"]);
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("FAIL     good: mean fulcrum_error_m of dong20 = "),
        "{stdout}"
    );
    assert!(stdout.contains("regressed from the baseline's"), "{stdout}");

    // Bad flags and files: exit 1, named.
    let o = fulcrum(&["test", s, "--baseline", b, "--tolerance", "ten"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o).1.contains("--tolerance = \"ten\""),
        "{:?}",
        text(&o)
    );
    std::fs::write(&base, "scene,expectation,value\ngood,x,abc\n").expect("writes");
    let o = fulcrum(&["test", s, "--baseline", b]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("baseline.csv"), "{:?}", text(&o));
    let o = fulcrum(&["test", dir.path().join("nothing").to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(1));
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    let o = fulcrum(&["test", empty.to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o).1.contains("no scene with [[expect]]"),
        "{:?}",
        text(&o)
    );
    let o = fulcrum(&["test", s, "--shard", "3/2"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("--shard"), "{:?}", text(&o));
}

fn interrupt_after(args: &[&str], wait_for: &Path, signal: &str) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starts");
    let started = std::time::Instant::now();
    while std::fs::metadata(wait_for).map_or(0, |m| m.len()) < 100_000 {
        assert!(started.elapsed().as_secs() < 60, "no rows after 60 s");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    child.wait_with_output().expect("ends")
}

#[test]
fn an_interrupt_before_the_checks_exits_4_with_the_files_whole_and_skipped_cases() {
    let dir = tempfile::tempdir().expect("tmp");
    let long = scene(
        dir.path(),
        "long",
        600.0,
        0.2,
        &format!("{EKF_BELOW}0.01\n"),
    );
    let long = long.to_str().expect("utf-8");
    let out = dir.path().join("out");
    let o = interrupt_after(
        &[
            "run",
            long,
            "--no-rrd",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        &out.join("long.csv"),
        "-TERM",
    );
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(4), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("expectations not checked: the run was cut short"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("long.csv")).expect("csv");
    assert!(csv.ends_with('\n'), "the last row was cut");

    let junit = dir.path().join("junit.xml");
    let kept = dir.path().join("kept");
    let o = interrupt_after(
        &[
            "test",
            long,
            "--junit",
            junit.to_str().expect("utf-8"),
            "--out",
            kept.to_str().expect("utf-8"),
        ],
        &kept.join("long/long.csv"),
        "-INT",
    );
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(4), "{stdout}\n{stderr}");
    let xml = std::fs::read_to_string(&junit).expect("junit written on an interrupt");
    assert!(
        xml.contains(r#"skipped="1""#) && xml.contains("<skipped"),
        "{xml}"
    );
    assert!(kept.join("long/long.rrd").exists(), "the recording is kept");
}

/// `fulcrum test --shard K/N --junit` for every K, joined by `fulcrum test-merge`, is the report
/// one machine writes (every attribute but the wall-clock times), with its verdict (exit 3);
/// `--shard slurm` is the shard of the array task its environment names; and a missing or
/// repeated shard, a report cut short, a report not of a shard are refused, naming the file.
#[test]
fn sharded_junit_reports_join_into_the_one_machine_report() {
    let dir = tempfile::tempdir().expect("tmp");
    let scenes = dir.path().join("scenes");
    std::fs::create_dir_all(&scenes).expect("mkdir");
    scene(&scenes, "a", 1.0, 0.2, &format!("{EKF_BELOW}0.01\n"));
    scene(&scenes, "b", 1.0, 0.2, &format!("{EKF_BELOW}1e-6\n"));
    scene(&scenes, "c", 1.0, 0.2, &format!("{EKF_BELOW}0.01\n"));
    let s = scenes.to_str().expect("utf-8");
    let path = |name: &str| dir.path().join(name).to_str().expect("utf-8").to_owned();
    let one = path("one.xml");
    assert_eq!(
        fulcrum(&["test", s, "--junit", &one]).status.code(),
        Some(3)
    );
    let shards = [path("1.xml"), path("2.xml")];
    for (k, p) in shards.iter().enumerate() {
        let shard = format!("{}/2", k + 1);
        let o = fulcrum(&["test", s, "--shard", &shard, "--junit", p]);
        assert!(matches!(o.status.code(), Some(0 | 3)), "{:?}", text(&o));
    }
    let without_times = |p: &str| {
        let xml = std::fs::read_to_string(p).expect("report");
        let mut out = String::new();
        for (i, part) in xml.split(" time=\"").enumerate() {
            out.push_str(if i == 0 {
                part
            } else {
                part.split_once('"').map_or(part, |(_, rest)| rest)
            });
        }
        out
    };
    assert!(
        without_times(&shards[0]).contains("shard=\"1/2\" scenes=\"3\""),
        "{}",
        without_times(&shards[0])
    );
    let merged = path("merged.xml");
    let md = path("merged.md");
    let o = fulcrum(&[
        "test-merge",
        &shards[1],
        &shards[0],
        "--junit",
        &merged,
        "--summary-md",
        &md,
    ]);
    let (stdout, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(stdout.contains("2 shards, 3 scenes"), "{stdout}");
    assert!(stderr.contains("1 of 3 expectations failed"), "{stderr}");
    assert_eq!(without_times(&merged), without_times(&one));
    let summary = std::fs::read_to_string(&md).expect("md");
    assert!(
        summary.contains("2 of 3 expectations passed in 3 scenes (2 shards)"),
        "{summary}"
    );
    assert!(summary.contains("| ❌ | b |"), "{summary}");

    // --shard slurm: task 2 of an array 0-1 is shard 2/2.
    let slurm = path("slurm.xml");
    let o = Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args(["test", s, "--shard", "slurm", "--junit", &slurm])
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_MIN", "0")
        .env("SLURM_ARRAY_TASK_MAX", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .expect("runs");
    assert!(matches!(o.status.code(), Some(0 | 3)), "{:?}", text(&o));
    assert_eq!(without_times(&slurm), without_times(&shards[1]));
    let o = Command::new(env!("CARGO_BIN_EXE_fulcrum"))
        .args(["test", s, "--shard", "slurm"])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("SLURM_ARRAY_TASK_ID"), "{:?}", text(&o));

    // Refused, naming what is wrong, and nothing written.
    let cut = path("cut.xml");
    let full = std::fs::read_to_string(&shards[1]).expect("report");
    std::fs::write(&cut, &full[..full.len() * 2 / 3]).expect("writes");
    let other_run = path("other-run.xml");
    let start = full.find(" run=\"").expect("a run id") + 6;
    let mut other = full.clone();
    other.replace_range(start..start + 16, "0000000000000000");
    std::fs::write(&other_run, other).expect("writes");
    let out = path("refused.xml");
    for (inputs, needles) in [
        (
            vec![shards[0].clone(), other_run.clone()],
            vec!["other-run.xml", "run=\"0000000000000000\""],
        ),
        (vec![shards[0].clone()], vec!["shard 2/2 missing"]),
        (
            vec![shards[0].clone(), shards[0].clone(), shards[1].clone()],
            vec!["1.xml", "each shard once"],
        ),
        (vec![shards[0].clone(), cut.clone()], vec!["cut.xml"]),
        (vec![one.clone()], vec!["one.xml", "not sharded"]),
    ] {
        let mut args = vec!["test-merge"];
        args.extend(inputs.iter().map(String::as_str));
        args.extend(["--junit", &out]);
        let o = fulcrum(&args);
        assert_eq!(o.status.code(), Some(1), "{inputs:?}: {:?}", text(&o));
        for n in needles {
            assert!(text(&o).1.contains(n), "{n:?} not in {:?}", text(&o));
        }
        assert!(!Path::new(&out).exists());
    }
}
