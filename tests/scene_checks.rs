//! Scenario checks (`[[expect]]`, `fulcrum test`): the checked values are the run's own numbers
//! (the summary's, or recomputed from the per-step CSV); bounds pass and fail where they should;
//! an empty window is a failure, not a pass; baselines store exact values and catch a
//! regression injected into a scene; scenes are found in folders; sweeps still run scenes whose
//! expectations name an estimator the sweep relabels.

use fulcrum_experiments::expect::{Check, Status};
use fulcrum_experiments::scenario_checks::{
    Baseline, Comparison, SceneOutcome, TestOptions, Tolerance, compare, find_scenes, report_cases,
    run_scene_tests,
};
use fulcrum_experiments::{RunOptions, RunOutputs, RunSummary, run_scene_value};
use fulcrum_sim::expect::{Expectation, Statistic};
use fulcrum_sim::scene::Scene;
use fulcrum_tests::TextCsv;
use nalgebra::Point3;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn expectation(quantity: &str, estimator: Option<&str>) -> Expectation {
    Expectation {
        name: None,
        quantity: quantity.into(),
        estimator: estimator.map(String::from),
        statistic: Statistic::Mean,
        after: None,
        before: None,
        below: None,
        above: None,
        relative_to: None,
    }
}

/// The circle scene, 2 s, with `expect` instead of its own expectations.
fn circle_with(expect: Vec<Expectation>) -> Scene {
    let mut scene = Scene::load(&scene_path("circle.toml"))
        .expect("loads")
        .into_scene();
    scene.duration = fulcrum_sim::range::SimDuration::of(2.0);
    scene.expect = expect;
    scene
}

fn run(scene: Scene, out: Option<&Path>) -> RunSummary {
    let outputs = out.map(|dir| RunOutputs {
        dir: dir.to_owned(),
        csv: true,
        rrd: None,
        record: Default::default(),
    });
    run_scene_value(
        scene.compile(&scene_path("circle.toml")).expect("valid"),
        &RunOptions::default(),
        outputs.as_ref(),
        |_, _| true,
    )
    .expect("runs")
}

fn check<'a>(s: &'a RunSummary, id: &str) -> &'a Check {
    s.checks
        .iter()
        .find(|c| c.id == id)
        .unwrap_or_else(|| panic!("no check {id}: {:?}", s.checks))
}

/// Distances of the estimate `label` (a CSV column triple) from the truth `truth`, per row.
fn distances(csv: &TextCsv, label: &str, truth: &str) -> Vec<Option<f64>> {
    let col = |name: &str| -> Vec<f64> {
        csv.column(name)
            .iter()
            .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
            .collect()
    };
    let e = [
        col(&format!("{label}_x")),
        col(&format!("{label}_y")),
        col(&format!("{label}_z")),
    ];
    let t = [
        col(&format!("{truth}_x")),
        col(&format!("{truth}_y")),
        col(&format!("{truth}_z")),
    ];
    (0..e[0].len())
        .map(|k| {
            let est = Point3::new(e[0][k], e[1][k], e[2][k]);
            let tru = Point3::new(t[0][k], t[1][k], t[2][k]);
            est.x.is_finite().then(|| (est - tru).norm())
        })
        .collect()
}

#[test]
fn checked_values_are_the_summary_rows_and_the_per_step_csv_values() {
    let tmp = tempfile::tempdir().expect("tmp");
    let stat = |s: Statistic, e: Expectation| Expectation { statistic: s, ..e };
    let timed = |e: Expectation| Expectation {
        after: Some(0.5),
        before: Some(1.25),
        ..e
    };
    let ekf = expectation("fulcrum_error", Some("ekf"));
    let tip = expectation("tip_error", Some("ekf+refined"));
    let ratio = Expectation {
        relative_to: Some("raw".into()),
        ..tip.clone()
    };
    let summary = run(
        circle_with(vec![
            ekf.clone(),
            stat(Statistic::Rms, ekf.clone()),
            stat(Statistic::Max, ekf.clone()),
            stat(Statistic::Final, ekf.clone()),
            timed(ekf.clone()),
            timed(stat(Statistic::Max, ekf.clone())),
            tip.clone(),
            ratio,
            expectation("body_wall_force_n", None),
            expectation("invalid_samples", None),
        ]),
        Some(tmp.path()),
    );
    assert_eq!(summary.checks.len(), 10);
    // No bounds: every check passes (tracked for baselines), every one has a value.
    assert!(
        summary
            .checks
            .iter()
            .all(|c| c.passed() && c.value.is_some())
    );
    // The summary's window: the same accumulator as the summary rows, so the same bits.
    let row = summary.row("fulcrum_error_m", "ekf").expect("row");
    let v = |id: &str| check(&summary, id).value.expect("value");
    assert_eq!(v("mean fulcrum_error_m of ekf"), row.mean);
    assert_eq!(v("rms fulcrum_error_m of ekf"), row.rms);
    assert_eq!(v("max fulcrum_error_m of ekf"), row.max);
    let force = summary.row("body_wall_force_n", "-").expect("row");
    assert_eq!(v("mean body_wall_force_n"), force.mean);
    let tip_row = summary.row("tip_error_m", "ekf+refined").expect("row");
    let raw_row = summary.row("tip_error_m", "raw").expect("row");
    assert_eq!(
        v("mean tip_error_m of ekf+refined / raw"),
        tip_row.mean / raw_row.mean
    );
    assert_eq!(v("invalid_samples"), 0.0);

    // A time window and `final`, recomputed from the CSV (shortest round-trip numbers: the same
    // bits as in the run; the sums run in the same order, so they agree to the last bit; 1e-15
    // relative leaves room for nothing but a different summation order).
    let csv = TextCsv::read(&tmp.path().join("circle.csv"));
    let t: Vec<f64> = csv
        .column("t")
        .iter()
        .map(|v| v.parse().expect("t"))
        .collect();
    let d = distances(&csv, "ekf", "true_f");
    let window: Vec<f64> = t
        .iter()
        .zip(&d)
        .filter(|(t, _)| **t > 0.5 && **t <= 1.25)
        .filter_map(|(_, d)| *d)
        .collect();
    assert_eq!(window.len(), 750, "0.5 s < t ≤ 1.25 s at 1 kHz");
    let mean = window.iter().sum::<f64>() / window.len() as f64;
    let max = window.iter().copied().fold(f64::MIN, f64::max);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
    assert!(close(
        v("mean fulcrum_error_m of ekf after 0.5 s before 1.25 s"),
        mean
    ));
    assert_eq!(
        v("max fulcrum_error_m of ekf after 0.5 s before 1.25 s"),
        max
    );
    let last = d.last().copied().flatten().expect("an estimate at the end");
    assert_eq!(v("final fulcrum_error_m of ekf"), last);
}

#[test]
fn the_run_quantities_of_a_hand_scene_are_its_outcome() {
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    scene.expect = vec![
        expectation("stop_time", None),
        expectation("stop_distance", None),
        expectation("invalid_samples", None),
    ];
    let s = run_scene_value(
        scene.compile(&path).expect("valid"),
        &RunOptions::default(),
        None,
        |_, _| true,
    )
    .expect("runs");
    let hand = s.hand.as_ref().expect("a hand");
    let v = |id: &str| check(&s, id).value;
    assert_eq!(v("stop_time_s"), hand.stop_time);
    assert!(
        hand.stop_time.is_some(),
        "the subject lets go in this scene"
    );
    assert_eq!(v("stop_distance_m"), hand.slide_distance);
    assert_eq!(v("invalid_samples"), Some(s.invalid_samples as f64));
}

#[test]
fn bounds_pass_and_fail_with_their_margin_and_an_empty_window_fails() {
    let probe = run(
        circle_with(vec![expectation("fulcrum_error", Some("ekf"))]),
        None,
    );
    let value = probe.checks[0].value.expect("value");
    let bounded = |below: Option<f64>, above: Option<f64>, name: &str| Expectation {
        name: Some(name.into()),
        below,
        above,
        ..expectation("fulcrum_error", Some("ekf"))
    };
    let s = run(
        circle_with(vec![
            bounded(Some(value * 1.01), None, "below, passes"),
            bounded(Some(value * 0.99), None, "below, fails"),
            bounded(None, Some(value * 0.99), "above, passes"),
            bounded(None, Some(value * 1.01), "above, fails"),
            bounded(Some(value * 1.01), Some(value * 0.99), "between, passes"),
            // Strict bounds: the value itself is outside.
            bounded(Some(value), None, "below its own value, fails"),
            Expectation {
                name: Some("an empty window".into()),
                after: Some(1.5),
                before: Some(1.5005),
                below: Some(1.0),
                ..expectation("fulcrum_error", Some("ekf"))
            },
            Expectation {
                name: Some("no estimate yet".into()),
                before: Some(0.001),
                below: Some(1.0),
                ..expectation("fulcrum_error", Some("dong20"))
            },
        ]),
        None,
    );
    let status = |id: &str| check(&s, id).status;
    assert_eq!(status("below, passes"), Status::Pass);
    assert_eq!(status("below, fails"), Status::Fail);
    assert_eq!(status("above, passes"), Status::Pass);
    assert_eq!(status("above, fails"), Status::Fail);
    assert_eq!(status("between, passes"), Status::Pass);
    assert_eq!(status("below its own value, fails"), Status::Fail);
    assert_eq!(status("an empty window"), Status::NoValue);
    assert_eq!(status("no estimate yet"), Status::NoValue);
    let note = |id: &str| check(&s, id).note.clone().unwrap_or_default();
    assert!(
        note("an empty window").contains("holds no step"),
        "{}",
        note("an empty window")
    );
    assert!(
        note("no estimate yet").contains("dong20 gave no value"),
        "{}",
        note("no estimate yet")
    );
    // The same run, the same value (same scene, same seed).
    assert_eq!(check(&s, "below, fails").value, Some(value));
    let margin = check(&s, "below, fails").margin.expect("margin");
    assert_eq!(margin, value * 0.99 - value);
    assert!(margin < 0.0);
    // The message a CI report shows names the value, the bound and the margin.
    let m = check(&s, "below, fails").message();
    assert!(m.contains("below, fails = ") && m.contains("must be < ") && m.contains("margin -"));
    assert!(check(&s, "an empty window").message().contains("no value"));
    assert_eq!(s.failed_checks().count(), 5);
}

#[test]
fn a_changed_duration_or_an_interrupt_leaves_the_expectations_unchecked() {
    use fulcrum_experiments::scene_run::Unchecked;
    let scene = circle_with(vec![Expectation {
        below: Some(1.0),
        ..expectation("fulcrum_error", Some("ekf"))
    }]);
    let options = RunOptions {
        duration: Some(0.5),
        realtime: None,
    };
    let path = scene_path("circle.toml");
    let s = run_scene_value(
        scene.clone().compile(&path).expect("valid"),
        &options,
        None,
        |_, _| true,
    )
    .expect("runs");
    assert_eq!(s.unchecked, Some(Unchecked::DurationChanged));
    assert!(s.checks.is_empty());
    let s = run_scene_value(
        scene.compile(&path).expect("valid"),
        &RunOptions::default(),
        None,
        |done, _| done < 300,
    )
    .expect("runs");
    assert_eq!(s.unchecked, Some(Unchecked::CutShort));
    assert!(s.cut_short && s.checks.is_empty());
}

#[test]
fn a_run_stopped_before_its_summary_window_writes_the_summary_header_not_an_empty_file() {
    // 2 s: the window is the second half; stopped after 300 steps (0.3 s), nothing is in it.
    let tmp = tempfile::tempdir().expect("tmp");
    let outputs = RunOutputs {
        dir: tmp.path().to_owned(),
        csv: false,
        rrd: None,
        record: Default::default(),
    };
    let s = run_scene_value(
        circle_with(Vec::new())
            .compile(&scene_path("circle.toml"))
            .expect("valid"),
        &RunOptions::default(),
        Some(&outputs),
        |done, _| done < 300,
    )
    .expect("runs");
    assert!(s.cut_short && s.rows.is_empty());
    let text = std::fs::read_to_string(tmp.path().join("circle-summary.csv")).expect("summary");
    assert_eq!(text, "scene,quantity,estimator,mean,rms,max,samples\n");
}

/// Two copies of the circle scene in a folder (URDF path made absolute), the second with more
/// orientation noise; returns their paths.
fn scene_folder(dir: &Path, noise_deg: [f64; 2]) -> Vec<PathBuf> {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../urdf/achilles.urdf");
    let text = std::fs::read_to_string(scene_path("circle.toml")).expect("reads");
    let mut paths = Vec::new();
    for (k, noise) in noise_deg.iter().enumerate() {
        let mut v: toml::Table = text.parse().expect("toml");
        v["robot"]["urdf"] = toml::Value::String(urdf.display().to_string());
        v["sensors"]["wrist_noise_std_deg"] = toml::Value::Float(*noise);
        v["duration"] = toml::Value::Float(2.0);
        let p = dir.join(format!("circle{k}.toml"));
        std::fs::write(&p, toml::to_string(&v).expect("toml")).expect("writes");
        paths.push(p);
    }
    paths
}

#[test]
fn a_baseline_holds_exact_values_and_catches_an_injected_regression() {
    let tmp = tempfile::tempdir().expect("tmp");
    let never = AtomicBool::new(false);
    let opts = TestOptions::default();
    let scenes = scene_folder(tmp.path(), [0.2, 0.2]);
    let first = run_scene_tests(&scenes, &opts, None, &never, |_| {}, |_| {}).expect("runs");
    let file = tmp.path().join("baseline.csv");
    let n = Baseline::save(&file, &first, None).expect("saves");
    assert_eq!(n, 14, "7 expectations of circle.toml × 2 scenes");
    let baseline = Baseline::load(&file).expect("loads");
    assert_eq!(baseline, Baseline::of(&first), "read back to the same bits");
    // A shard saving only its scene keeps the other scene's rows whole (quantity, estimator,
    // statistic and value), so the file reads back as the full baseline.
    let sharded = tmp.path().join("sharded.csv");
    Baseline::save(&sharded, &first[..1], Some(&baseline)).expect("saves");
    assert_eq!(Baseline::load(&sharded).expect("loads"), baseline);
    assert_eq!(
        std::fs::read(&sharded).expect("reads"),
        std::fs::read(&file).expect("reads"),
        "the same file byte for byte"
    );
    // Same scenes, same seeds: every value within any tolerance, even 0.
    let again = run_scene_tests(&scenes, &opts, None, &never, |_| {}, |_| {}).expect("runs");
    for c in report_cases(&again, Some((&baseline, Tolerance::Absolute(0.0)))) {
        assert!(
            matches!(c.comparison, Some(Comparison::Within { .. })),
            "{}: {:?}",
            c.name(),
            c.comparison
        );
    }
    // The injected regression: 4× the orientation noise on the second scene. The EKF's error
    // rises (its ratio to Dong's stays within the hand-set bound: only the baseline sees it).
    scene_folder(tmp.path(), [0.2, 0.8]);
    let worse = run_scene_tests(&scenes, &opts, None, &never, |_| {}, |_| {}).expect("runs");
    let cases = report_cases(&worse, Some((&baseline, Tolerance::Relative(0.1))));
    let regressed: Vec<_> = cases
        .iter()
        .filter(|c| matches!(c.comparison, Some(Comparison::Regressed { .. })))
        .map(|c| (c.scene.name.as_str(), c.name().to_string()))
        .collect();
    assert!(
        regressed.contains(&("circle1", "mean fulcrum_error_m of ekf".into())),
        "{regressed:?}"
    );
    assert!(
        regressed.iter().all(|(s, _)| *s == "circle1"),
        "{regressed:?}"
    );
    let case = cases
        .iter()
        .find(|c| c.scene.name == "circle1" && c.name() == "mean fulcrum_error_m of ekf")
        .expect("case");
    assert_eq!(
        case.verdict(),
        fulcrum_experiments::scenario_checks::Verdict::Fail
    );
    assert!(case.message().contains("regressed from the baseline's"));
    // Which way is worse: below → up, above → down.
    let c = &worse[1].checks()[0];
    let base = c.value.expect("value");
    assert_eq!(
        compare(c, Some(base * 0.5), Tolerance::Relative(0.1)),
        Some(Comparison::Regressed {
            base: base * 0.5,
            allowed: Tolerance::Relative(0.1).allowed(base * 0.5)
        })
    );
    assert_eq!(
        compare(c, Some(base * 2.0), Tolerance::Relative(0.1)),
        Some(Comparison::Improved { base: base * 2.0 })
    );
    assert_eq!(
        compare(c, None, Tolerance::Relative(0.1)),
        Some(Comparison::New)
    );
}

#[test]
fn tolerances_parse_as_percentages_or_amounts_and_refuse_nonsense() {
    assert_eq!(Tolerance::parse("10%").ok(), Some(Tolerance::Relative(0.1)));
    assert_eq!(
        Tolerance::parse(" 2.5 % ").ok(),
        Some(Tolerance::Relative(0.025))
    );
    assert_eq!(
        Tolerance::parse("1e-4").ok(),
        Some(Tolerance::Absolute(1e-4))
    );
    for bad in [
        "", "%", "ten", "-1%", "-0.1", "NaN", "inf", "1e300", "2000%",
    ] {
        let e = Tolerance::parse(bad).expect_err(bad).to_string();
        assert!(e.contains("--tolerance"), "{bad}: {e}");
    }
}

#[test]
fn bad_baseline_files_are_errors_naming_the_file_and_line() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cases = [
        ("scene,expectation\ncircle,x\n", "missing column `value`"),
        (
            "scene,expectation,value\ncircle,x,0.1\ncircle,y,abc\n",
            "line: 3",
        ),
        ("scene,expectation,value\ncircle,x,inf\n", ":2"),
        (
            "scene,expectation,value\ncircle,x,1\ncircle,x,2\n",
            "baseline.csv:3",
        ),
    ];
    for (text, wanted) in cases {
        let p = tmp.path().join("baseline.csv");
        std::fs::write(&p, text).expect("writes");
        let e = fulcrum_sim::error_chain(&Baseline::load(&p).expect_err(text));
        assert!(
            e.contains("baseline.csv") && e.contains(wanted),
            "{text:?}: {e}"
        );
    }
}

#[test]
fn scenes_are_found_in_folders_by_their_expectations() {
    let tmp = tempfile::tempdir().expect("tmp");
    let nested = tmp.path().join("a/b");
    std::fs::create_dir_all(&nested).expect("mkdir");
    let with = scene_folder(&nested, [0.2, 0.2]);
    std::fs::write(tmp.path().join("sweep.toml"), "[sweep]\nseeds = 2\n").expect("writes");
    std::fs::write(tmp.path().join("broken.toml"), "duration = [\n").expect("writes");
    std::fs::write(tmp.path().join("notes.txt"), "expect").expect("writes");
    let found = find_scenes(&[tmp.path().to_owned()]).expect("finds");
    let mut wanted = vec![
        tmp.path().join("broken.toml"),
        with[0].clone(),
        with[1].clone(),
    ];
    wanted.sort();
    assert_eq!(found, wanted, "scenes with [[expect]] and the broken file");
    // A broken file is an error case in the report, not a silent skip; the others run.
    let never = AtomicBool::new(false);
    let results = run_scene_tests(
        &found,
        &TestOptions::default(),
        None,
        &never,
        |_| {},
        |_| {},
    )
    .expect("runs");
    let errors: Vec<_> = results
        .iter()
        .filter(|r| matches!(r.outcome, SceneOutcome::Error(_)))
        .map(|r| r.name.as_str())
        .collect();
    assert_eq!(errors, ["broken"]);
    // A file given by name without expectations: nothing to test, said so.
    let e = find_scenes(&[tmp.path().join("sweep.toml")]).expect_err("no expect");
    assert!(e.to_string().contains("sweep.toml"), "{e}");
    // Shards split the sorted scenes.
    let shard = |k| {
        let s = fulcrum_experiments::Shard::parse(&format!("{k}/2")).expect("shard");
        let opts = TestOptions {
            shard: Some(s),
            threads: Some(1),
        };
        run_scene_tests(&found, &opts, None, &never, |_| {}, |_| {})
            .expect("runs")
            .into_iter()
            .map(|r| r.name)
            .collect::<Vec<_>>()
    };
    assert_eq!(shard(1), ["circle0", "broken"]);
    assert_eq!(shard(2), ["circle1"]);
}

#[test]
fn two_scenes_of_one_name_are_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let paths = scene_folder(tmp.path(), [0.2, 0.3]);
    for p in &paths {
        let text = std::fs::read_to_string(p).expect("reads");
        std::fs::write(p, format!("name = \"same\"\n{text}")).expect("writes");
    }
    let never = AtomicBool::new(false);
    let e = run_scene_tests(
        &paths,
        &TestOptions::default(),
        None,
        &never,
        |_| {},
        |_| {},
    )
    .expect_err("same names");
    assert!(e.to_string().contains("\"same\""), "{e}");
}

#[test]
fn more_expectations_than_a_scene_may_hold_are_refused_as_a_count() {
    let many = (0..1001)
        .map(|k| Expectation {
            name: Some(format!("n{k}")),
            ..expectation("body_wall_force", None)
        })
        .collect();
    let e = circle_with(many)
        .compile(&scene_path("circle.toml"))
        .expect("valid")
        .validate_expectations()
        .expect_err("too many");
    assert!(
        e.to_string()
            .contains("expect = 1001 tables is invalid: it must be at most 1000"),
        "{e}"
    );
}

#[test]
fn a_sweep_runs_a_scene_whose_expectations_name_an_estimator_it_relabels() {
    // circle.toml expects `dong20`; at buffer_len = 50 the estimator is `dong50`.
    let spec = fulcrum_experiments::SweepSpec {
        scene: scene_path("circle.toml"),
        seeds: 1,
        duration: None,
        set: vec![
            fulcrum_experiments::SweptParameter::parse("estimators.dong.0.buffer_len=20,50")
                .expect("parses"),
        ],
    };
    let plan = fulcrum_experiments::plan_sweep(&spec).expect("plans");
    assert!(plan.points.iter().all(|p| p.scene.expect.is_empty()));
    // And run alone, the relabelled scene's expectation is an error naming it.
    let mut scene = Scene::load(&scene_path("circle.toml"))
        .expect("loads")
        .into_scene();
    scene.estimators.dong[0].buffer_len = 50;
    let e = scene
        .compile(&scene_path("circle.toml"))
        .expect("valid")
        .validate_expectations()
        .expect_err("dong20 is gone");
    let msg = e.to_string();
    assert!(msg.contains("expect[1].relative_to = \"dong20\""), "{msg}");
    assert!(msg.contains("dong50"), "{msg}");
}

/// A scene is checked once per run: `fulcrum run`'s path (read, compile, run with or without
/// `--duration`) validates it once, and a task's episodes (built from its compiled scene, reset
/// with new seeds) never again. The count is the calling thread's: these runs build their world
/// on it.
#[test]
fn a_scene_is_validated_once_per_run() {
    use fulcrum_sim::scene::validations_on_this_thread as validations;
    let path = scene_path("circle.toml");
    for duration in [None, Some(0.05)] {
        let before = validations();
        let options = RunOptions {
            duration,
            realtime: None,
        };
        let s = fulcrum_experiments::run_scene(&path, &options, None, |done, _| done < 50)
            .expect("runs");
        assert!(s.steps > 0);
        assert_eq!(validations() - before, 1, "--duration {duration:?}");
    }
    let scene = Scene::load(&path).expect("loads");
    let before = validations();
    let cfg =
        fulcrum_experiments::task::TaskConfig::new(fulcrum_experiments::task::TaskKind::Circle);
    let mut env = fulcrum_experiments::task::TaskEnv::new(&scene, cfg, 7).expect("task");
    for seed in 0..3 {
        env.reset(seed).expect("reset");
    }
    assert_eq!(validations(), before, "a task checks nothing again");
    // A scene changed in code is a scene again, compiled anew (once).
    let mut changed = scene.into_scene();
    changed.seed = 3;
    let before = validations();
    fulcrum_sim::world::World::from_scene(&changed, &path).expect("builds");
    assert_eq!(validations() - before, 1);
}

/// The files a scene reads, which no output may replace: the scene file, its URDF and, here, a
/// fixture's mesh; a replay's recording and a table wall's curve are listed too.
#[test]
fn a_compiled_scene_lists_every_file_it_reads() {
    let organs = scene_path("haptic-organs.toml");
    let scene = Scene::load(&organs).expect("loads");
    let names: Vec<String> = scene
        .inputs()
        .iter()
        .map(|p| {
            p.file_name()
                .expect("a file")
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    assert_eq!(names[0], "haptic-organs.toml", "{names:?}");
    assert!(names.iter().any(|n| n.ends_with(".urdf")), "{names:?}");
    assert!(names.iter().any(|n| n == "liver.obj"), "{names:?}");
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        dir.path().join("curve.csv"),
        "deflection,force\n0,0\n0.001,1.5\n0.004,9\n",
    )
    .expect("curve");
    let mut s = Scene::load(&scene_path("circle.toml"))
        .expect("loads")
        .into_scene();
    s.robot.urdf = scene.urdf_path(&organs);
    s.body_wall.lateral = toml::from_str::<fulcrum_sim::scene::BodyWallSection>(
        "lateral = { kind = \"table\", file = \"curve.csv\", damping = 5.0 }",
    )
    .expect("a table wall")
    .lateral;
    let at = dir.path().join("table.toml");
    s.resolve_files(&at).expect("reads the curve");
    let compiled = s.compile(&at).expect("valid");
    assert!(
        compiled.inputs().contains(&dir.path().join("curve.csv")),
        "{:?}",
        compiled.inputs()
    );
}
