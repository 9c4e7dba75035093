//! `fulcrum sweep`: shards merge to the one-machine file byte for byte, a re-run is identical,
//! an interrupted sweep resumes to the same file, and a bad parameter fails before anything runs.

use fulcrum_experiments::{
    Shard, SweepRun, SweepSpec, SweptParameter, merge_shards, plan_sweep, run_scene_sweep,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

fn spec() -> SweepSpec {
    SweepSpec {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/circle.toml"),
        seeds: 3,
        duration: Some(0.3),
        set: vec![
            SweptParameter::parse("body_wall.lateral.stiffness=500,2000").expect("parses"),
            SweptParameter::parse("sensors.wrist_noise_std_deg=0.1,0.4").expect("parses"),
        ],
    }
}

fn try_run(
    out: &Path,
    shard: Option<Shard>,
    resume: bool,
    overwrite: bool,
    stop_after: Option<usize>,
) -> Result<PathBuf, fulcrum_experiments::ExperimentError> {
    let plan = plan_sweep(&spec()).expect("plans");
    let done = AtomicUsize::new(0);
    Ok(run_scene_sweep(
        &plan,
        &SweepRun {
            out: out.to_owned(),
            shard,
            resume,
            overwrite,
        },
        || {
            done.fetch_add(1, Ordering::SeqCst);
        },
        || stop_after.is_some_and(|n| done.load(Ordering::SeqCst) >= n),
    )?
    .csv)
}

fn run(out: &Path, shard: Option<Shard>, resume: bool, stop_after: Option<usize>) -> PathBuf {
    try_run(out, shard, resume, false, stop_after).expect("runs")
}

#[test]
fn three_shards_merge_to_the_one_machine_file_byte_for_byte_and_reruns_are_identical() {
    let tmp = tempfile::tempdir().expect("tmp");
    let one = std::fs::read(run(&tmp.path().join("one"), None, false, None)).expect("one");
    let again = std::fs::read(run(&tmp.path().join("again"), None, false, None)).expect("again");
    assert!(one == again, "a re-run of the same sweep differs");
    let shards: Vec<PathBuf> = (1..=3)
        .map(|k| {
            run(
                &tmp.path().join(format!("shard{k}")),
                Some(Shard { index: k, count: 3 }),
                false,
                None,
            )
        })
        .collect();
    // Shards are disjoint and each is much smaller than the whole.
    for s in &shards {
        assert!(std::fs::metadata(s).expect("shard").len() < one.len() as u64 / 2);
    }
    let merged = tmp.path().join("merged.csv");
    assert_eq!(merge_shards(&shards, &merged).expect("merges"), 12);
    assert!(
        std::fs::read(&merged).expect("merged") == one,
        "merged shards differ"
    );
    // A missing shard or one given twice is refused.
    let e = merge_shards(&shards[..2], &tmp.path().join("x.csv")).expect_err("missing");
    assert!(e.to_string().contains("missing"), "{e}");
    let twice = [shards[0].clone(), shards[0].clone()];
    let e = merge_shards(&twice, &tmp.path().join("y.csv")).expect_err("twice");
    assert!(e.to_string().contains("one shard only"), "{e}");
}

/// The lines of a CSV file (header first), and writing them back.
fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .expect("reads")
        .lines()
        .map(String::from)
        .collect()
}

fn write_lines(path: &Path, lines: &[String]) {
    std::fs::write(path, lines.join("\n") + "\n").expect("writes");
}

fn run_of(line: &str) -> usize {
    line.split(',')
        .next()
        .and_then(|r| r.parse().ok())
        .expect("run")
}

#[test]
fn merge_refuses_a_shard_missing_its_last_run_or_cut_inside_a_run_naming_the_run() {
    // Regression: a shard missing its last run, or cut in the middle of one, merged with exit 0
    // ("5 runs").
    let tmp = tempfile::tempdir().expect("tmp");
    let shards: Vec<PathBuf> = (1..=2)
        .map(|k| {
            run(
                &tmp.path().join(format!("shard{k}")),
                Some(Shard { index: k, count: 2 }),
                false,
                None,
            )
        })
        .collect();
    let whole = lines(&shards[1]);
    let last_run = run_of(whole.last().expect("rows"));
    assert_eq!(last_run, 11, "shard 2/2 of 12 runs ends with run 11");
    let edited = tmp.path().join("edited.csv");
    let merged = tmp.path().join("merged.csv");
    let refused = |lines: Vec<String>, needles: &[&str]| {
        write_lines(&edited, &lines);
        let e = merge_shards(&[shards[0].clone(), edited.clone()], &merged).expect_err("refused");
        let e = fulcrum_sim::error_chain(&e);
        for n in needles {
            assert!(e.contains(n), "{n:?} not in {e}");
        }
        assert!(!merged.exists(), "nothing written on a refused merge");
    };
    // The whole last run missing: the sweep's size says it should be there.
    refused(
        whole
            .iter()
            .filter(|l| run_of_or(l) != Some(11))
            .cloned()
            .collect(),
        &["1 of 12 runs missing", "run 11"],
    );
    // The last run cut after some of its rows (a complete last line, no end row).
    let mut cut = whole.clone();
    cut.pop();
    refused(cut, &["run 11", "cut short", "--resume"]);
    // A run cut in the middle of the file, the next one after it.
    let end_of_run_5 = whole
        .iter()
        .position(|l| run_of_or(l) == Some(5) && l.contains(",simulated_s,"))
        .expect("run 5 ends");
    let mut middle = whole.clone();
    middle.remove(end_of_run_5);
    refused(middle, &["run 5", "run 7 follows"]);
    // A run given twice in one shard.
    let mut twice = whole.clone();
    let run_3: Vec<String> = whole
        .iter()
        .filter(|l| run_of_or(l) == Some(3))
        .cloned()
        .collect();
    twice.extend(run_3);
    refused(twice, &["run 3", "each run once"]);
    // A shard of another sweep: another size (`planned_runs`, the last column but one), or the
    // same size and header but another sweep (`sweep_id`, the last).
    let with_end = |end: &str| -> Vec<String> {
        whole
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let parts: Vec<&str> = l.rsplitn(3, ',').collect();
                match (i, parts.as_slice()) {
                    (0, _) => l.clone(),
                    (_, [_, _, head]) => format!("{head},{end}"),
                    _ => l.clone(),
                }
            })
            .collect()
    };
    let id = whole[1].rsplit(',').next().expect("an id").to_owned();
    assert_eq!(id.len(), 16, "sweep_id: 16 hex digits, {id}");
    refused(
        with_end(&format!("14,{id}")),
        &["planned_runs = 14", "planned_runs = 12"],
    );
    refused(
        with_end("12,0123456789abcdef"),
        &[
            "sweep_id = 0123456789abcdef",
            &format!("sweep_id = {id}"),
            "run 1",
        ],
    );
    // Untouched, the two merge.
    assert_eq!(merge_shards(&shards, &merged).expect("merges"), 12);
}

fn run_of_or(line: &str) -> Option<usize> {
    line.split(',').next().and_then(|r| r.parse().ok())
}

#[test]
fn resume_drops_a_cut_last_run_and_refuses_a_hole_or_a_foreign_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let whole = std::fs::read(run(&tmp.path().join("whole"), None, false, None)).expect("whole");
    let dir = tmp.path().join("cut");
    let partial = run(&dir, None, false, Some(5));
    let original = lines(&partial);
    let runs: Vec<usize> = {
        let mut r: Vec<usize> = original[1..].iter().map(|l| run_of(l)).collect();
        r.dedup();
        r
    };
    assert!(runs.len() >= 3, "runs finished: {runs:?}");

    // A run in the middle without its end row (the file was edited or concatenated): refused,
    // naming the run; the partial file is left as it was.
    let mut hole = original.clone();
    let end = hole
        .iter()
        .position(|l| run_of_or(l) == Some(runs[0]) && l.contains(",simulated_s,"))
        .expect("end row");
    hole.remove(end);
    write_lines(&partial, &hole);
    let e = fulcrum_sim::error_chain(&try_run(&dir, None, true, false, None).expect_err("hole"));
    assert!(
        e.contains(&format!("run {}", runs[0])) && e.contains("simulated_s"),
        "{e}"
    );
    assert_eq!(lines(&partial), hole);

    // A run of another sweep with the same header (other values): refused, naming the run.
    let foreign: Vec<String> = original
        .iter()
        .map(|l| {
            if run_of_or(l) != Some(runs[1]) {
                return l.clone();
            }
            let mut fields: Vec<&str> = l.split(',').collect();
            fields[1] = "777";
            fields.join(",")
        })
        .collect();
    write_lines(&partial, &foreign);
    let e = fulcrum_sim::error_chain(&try_run(&dir, None, true, false, None).expect_err("foreign"));
    assert!(
        e.contains(&format!("run {}", runs[1])) && e.contains("777"),
        "{e}"
    );

    // The last run cut after whole lines (no end row): dropped and run again, and the sweep
    // completes to the same file as one uninterrupted run.
    let mut cut = original.clone();
    cut.pop();
    write_lines(&partial, &cut);
    let resumed = run(&dir, None, true, None);
    assert!(
        std::fs::read(&resumed).expect("resumed") == whole,
        "resumed sweep differs"
    );
}

#[test]
fn an_interrupted_sweep_reports_the_runs_it_finished_not_the_planned_ones() {
    // Regression: an interrupted sweep printed "600 runs" when 42 had run.
    let tmp = tempfile::tempdir().expect("tmp");
    let plan = plan_sweep(&spec()).expect("plans");
    let done = AtomicUsize::new(0);
    let outcome = run_scene_sweep(
        &plan,
        &SweepRun {
            out: tmp.path().to_owned(),
            shard: None,
            resume: false,
            overwrite: false,
        },
        || {
            done.fetch_add(1, Ordering::SeqCst);
        },
        || done.load(Ordering::SeqCst) >= 3,
    )
    .expect("runs");
    let in_file = {
        let mut runs: Vec<usize> = lines(&outcome.csv)[1..].iter().map(|l| run_of(l)).collect();
        runs.dedup();
        runs.len()
    };
    assert_eq!(outcome.runs, 12);
    assert!(outcome.ran < 12, "{}", outcome.ran);
    assert_eq!(
        outcome.ran, in_file,
        "the runs reported are the runs written"
    );
}

#[test]
fn an_interrupted_sweep_keeps_its_runs_and_resumes_to_the_same_file() {
    let tmp = tempfile::tempdir().expect("tmp");
    let whole = std::fs::read(run(&tmp.path().join("whole"), None, false, None)).expect("whole");
    let dir = tmp.path().join("cut");
    let partial = run(&dir, None, false, Some(4));
    assert!(
        partial.ends_with("circle.partial.csv"),
        "{}",
        partial.display()
    );
    // Simulate a kill in the middle of a write: a cut last line.
    let mut text = std::fs::read_to_string(&partial).expect("partial");
    let kept_lines = text.lines().count();
    assert!(kept_lines > 1, "some runs finished");
    text.push_str("7,500,0.1,1,123,fulcrum_err");
    std::fs::write(&partial, text).expect("write");
    // Regression: a sweep without --resume into this folder overwrote the finished runs. It is
    // refused now, naming both ways out, and the partial file is untouched.
    let before = std::fs::read(&partial).expect("partial");
    let err =
        fulcrum_sim::error_chain(&try_run(&dir, None, false, false, None).expect_err("refused"));
    assert!(
        err.contains("--resume") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(std::fs::read(&partial).expect("partial"), before);
    let resumed = run(&dir, None, true, None);
    assert!(resumed.ends_with("circle.csv"));
    assert!(
        std::fs::read(&resumed).expect("resumed") == whole,
        "resumed sweep differs"
    );
    assert!(
        !partial.exists(),
        "the partial file is removed once complete"
    );
}

#[test]
fn a_bad_parameter_path_or_type_is_refused_before_anything_runs() {
    let mut s = spec();
    s.set
        .push(SweptParameter::parse("body_wall.stiffnes=1").expect("parses"));
    let e = plan_sweep(&s).expect_err("no such path").to_string();
    assert!(e.contains("body_wall.stiffnes"), "{e}");
    let mut s = spec();
    s.set
        .push(SweptParameter::parse("physics_substeps=fast").expect("parses"));
    let e = plan_sweep(&s).expect_err("wrong type").to_string();
    assert!(e.contains("physics_substeps") && e.contains("fast"), "{e}");
    let mut s = spec();
    s.set
        .push(SweptParameter::parse("physics_substeps=0").expect("parses"));
    let e = plan_sweep(&s).expect_err("out of range").to_string();
    assert!(e.contains("physics_substeps"), "{e}");
    assert!(Shard::parse("0/3").is_err() && Shard::parse("4/3").is_err());
    assert_eq!(
        Shard::parse("2/3").expect("ok"),
        Shard { index: 2, count: 3 }
    );
}

/// `--set-file body_wall=…`: a sweep over whole wall sections read from files, each run labelled
/// by its file's stem; a table wall's CSV is found relative to its wall file.
#[test]
fn a_sweep_over_three_wall_files_labels_each_run_by_its_file() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let tmp = tempfile::tempdir().expect("tmp");
    std::fs::create_dir_all(tmp.path().join("walls/data")).expect("mkdir");
    // A measured-looking table, its CSV beside the wall file (relative to it, not the scene).
    std::fs::write(
        tmp.path().join("walls/data/curve.csv"),
        "deflection,force\n0,0\n0.001,1.5\n0.002,3.5\n0.004,9\n",
    )
    .expect("writes");
    std::fs::write(
        tmp.path().join("walls/measured.toml"),
        "lateral = { kind = \"table\", file = \"data/curve.csv\", damping = 5.0 }\n",
    )
    .expect("writes");
    let files = format!(
        "body_wall={},{},{}",
        root.join("scenes/walls/soft.toml").display(),
        root.join("scenes/walls/stiff.toml").display(),
        tmp.path().join("walls/measured.toml").display()
    );
    let spec = SweepSpec {
        scene: root.join("scenes/circle.toml"),
        seeds: 1,
        duration: Some(1.0),
        set: vec![SweptParameter::parse_files(&files).expect("reads the wall files")],
    };
    let plan = plan_sweep(&spec).expect("plans");
    let csv = run_scene_sweep(
        &plan,
        &SweepRun {
            out: tmp.path().join("out"),
            shard: None,
            resume: false,
            overwrite: false,
        },
        || {},
        || false,
    )
    .expect("runs")
    .csv;
    let t = fulcrum_tests::TextCsv::read(&csv);
    let walls = t.column("body_wall");
    let quantity = t.column("quantity");
    let mean = t.column("mean");
    let deflection = |wall: &str| -> f64 {
        (0..t.rows.len())
            .find(|&k| walls[k] == wall && quantity[k] == "body_wall_deflection_m")
            .map(|k| mean[k].parse().expect("a number"))
            .unwrap_or_else(|| panic!("no deflection row for {wall}"))
    };
    // 200 N/m, 10 kN/m and the table's ~1.5 kN/m: the soft wall gives most, the stiff least.
    let (soft, stiff, measured) = (
        deflection("soft"),
        deflection("stiff"),
        deflection("measured"),
    );
    assert!(
        soft > measured && measured > stiff,
        "{soft} {measured} {stiff}"
    );
    // A bad wall file is an error naming it.
    std::fs::write(
        tmp.path().join("walls/bad.toml"),
        "lateral = { kind = \"linear\" }\n",
    )
    .expect("writes");
    let spec = SweepSpec {
        set: vec![
            SweptParameter::parse_files(&format!(
                "body_wall={}",
                tmp.path().join("walls/bad.toml").display()
            ))
            .expect("reads"),
        ],
        ..spec
    };
    let e = plan_sweep(&spec).expect_err("no stiffness").to_string();
    assert!(e.contains("stiffness"), "{e}");
    let e = SweptParameter::parse_files("body_wall=/nonexistent/wall.toml").expect_err("missing");
    assert!(e.to_string().contains("/nonexistent/wall.toml"), "{e}");
}

/// A value given twice would be two points of one, their runs pooled as extra seeds (the spread
/// underestimated); a path given twice is named with the flag that gave it.
#[test]
fn a_value_or_a_path_given_twice_is_refused_naming_its_flag() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let soft = root.join("scenes/walls/soft.toml");
    let twice =
        SweptParameter::parse_files(&format!("body_wall={},{}", soft.display(), soft.display()))
            .expect("reads");
    let with = |set: Vec<SweptParameter>| SweepSpec { set, ..spec() };
    let e = plan_sweep(&with(vec![twice]))
        .expect_err("twice")
        .to_string();
    assert!(e.starts_with("--set-file = body_wall="), "{e}");
    assert!(e.contains("distinct values"), "{e}");
    let e = plan_sweep(&with(vec![
        SweptParameter::parse("sensors.wrist_noise_std_deg=0.1,0.2,0.1").expect("parses"),
    ]))
    .expect_err("twice")
    .to_string();
    assert!(e.contains("--set = sensors.wrist_noise_std_deg=0.1"), "{e}");
    let file =
        SweptParameter::parse_files(&format!("body_wall={}", soft.display())).expect("reads");
    let e = plan_sweep(&with(vec![file.clone(), file]))
        .expect_err("path twice")
        .to_string();
    assert!(e.starts_with("--set-file = body_wall"), "{e}");
    // A path of a `[sweep]` file given again by --set: named with both places.
    let dir = tempfile::tempdir().expect("tmp");
    let config = dir.path().join("sweep.toml");
    std::fs::write(
        &config,
        format!(
            "[sweep]\nscene = {:?}\n[sweep.set]\n\"body_wall.lateral.stiffness\" = [200, 500]\n",
            root.join("scenes/circle.toml").display().to_string()
        ),
    )
    .expect("writes");
    // A `[sweep]` file's errors are a scene's: the field, its line, numbers short, and a hint
    // for an unquoted dotted path.
    for (body, expected) in [
        (
            "seeds = 1e300\n",
            "sweep.seeds (line 3): invalid type: floating point `1e300`, expected a whole number ≥ 0",
        ),
        (
            "[sweep.set]\nbody_wall.lateral.stiffness = [200]\n",
            "quote a dotted path",
        ),
    ] {
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, format!("[sweep]\nscene = \"circle.toml\"\n{body}")).expect("writes");
        let e = SweepSpec::from_file(&bad).expect_err(body).to_string();
        assert!(
            e.starts_with(&bad.display().to_string()) && e.contains(expected),
            "{e}"
        );
    }
    let mut from_file = SweepSpec::from_file(&config).expect("reads");
    from_file
        .set
        .push(SweptParameter::parse("body_wall.lateral.stiffness=300").expect("parses"));
    let e = plan_sweep(&from_file).expect_err("path twice").to_string();
    assert!(
        e.starts_with("--set = body_wall.lateral.stiffness")
            && e.contains(&format!("given by {} [sweep.set] too", config.display())),
        "{e}"
    );
    // 200 and 200.0 are one value; a path inside another swept path would be replaced by it.
    let e = plan_sweep(&with(vec![
        SweptParameter::parse("body_wall.lateral.stiffness=200,200.0").expect("parses"),
    ]))
    .expect_err("one value")
    .to_string();
    assert!(e.contains("distinct values"), "{e}");
    let file =
        SweptParameter::parse_files(&format!("body_wall={}", soft.display())).expect("reads");
    let e = plan_sweep(&with(vec![
        SweptParameter::parse("body_wall.lateral.stiffness=200,500").expect("parses"),
        file,
    ]))
    .expect_err("nested")
    .to_string();
    assert!(
        e.starts_with("--set = body_wall.lateral.stiffness")
            && e.contains("body_wall is swept too"),
        "{e}"
    );
}

/// The sweep's identity (`sweep_id`) names the sweep, not where it was started from: the same
/// scene given by another path gives the same id; another duration, seed count or scene seed
/// does not, so their shards are not merged and `--resume` does not keep their runs.
#[test]
fn the_sweep_id_is_the_sweeps_and_not_its_paths() {
    let base = plan_sweep(&spec()).expect("plans").id;
    let roundabout = SweepSpec {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/../scenes/circle.toml"),
        ..spec()
    };
    assert_eq!(plan_sweep(&roundabout).expect("plans").id, base);
    for other in [
        SweepSpec {
            duration: Some(0.4),
            ..spec()
        },
        SweepSpec { seeds: 2, ..spec() },
        SweepSpec {
            set: vec![
                SweptParameter::parse("body_wall.lateral.stiffness=500,2001").expect("parses"),
                SweptParameter::parse("sensors.wrist_noise_std_deg=0.1,0.4").expect("parses"),
            ],
            ..spec()
        },
    ] {
        assert_ne!(plan_sweep(&other).expect("plans").id, base);
    }
    // The scene's seed.
    let tmp = tempfile::tempdir().expect("tmp");
    let text = std::fs::read_to_string(spec().scene)
        .expect("scene")
        .replacen("seed = 1", "seed = 2", 1)
        .replace(
            "../urdf/",
            &format!("{}/../urdf/", env!("CARGO_MANIFEST_DIR")),
        );
    let reseeded = tmp.path().join("circle.toml");
    std::fs::write(&reseeded, text).expect("writes");
    let plan = plan_sweep(&SweepSpec {
        scene: reseeded,
        ..spec()
    })
    .expect("plans");
    assert_ne!(plan.id, base);
    // A partial file of the other sweep is not resumed.
    let dir = tmp.path().join("out");
    run(&dir, None, false, Some(2));
    let e = run_scene_sweep(
        &plan,
        &SweepRun {
            out: dir,
            shard: None,
            resume: true,
            overwrite: false,
        },
        || {},
        || false,
    )
    .expect_err("another sweep's runs");
    assert!(fulcrum_sim::error_chain(&e).contains("sweep_id"), "{e}");
}
