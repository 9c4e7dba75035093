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
