//! `fulcrum test`: the scenes' expectations as a CI verdict.

use crate::util::{EXIT_EXPECTATION_FAILED, EXIT_INTERRUPTED, Verdict};
use anyhow::{Result, bail};
use clap::Args;
use fulcrum_experiments::Shard;
use fulcrum_experiments::scenario_checks::{
    Baseline, JunitShard, ReportCase, SceneOutcome, SceneResult, Tally, TestOptions, Tolerance,
    baseline_lines, find_scenes, junit_xml, merge_junit, report_cases, run_scene_tests,
    scene_heading, scenes_id, summary_markdown,
};
use std::path::PathBuf;
use std::sync::atomic::Ordering;

#[derive(Args)]
pub struct TestArgs {
    /// Scene files, or folders searched (recursively) for scenes with `[[expect]]` tables.
    #[arg(default_value = "scenes")]
    paths: Vec<PathBuf>,
    /// Write a JUnit XML report here (a test suite per scene, a test case per expectation).
    #[arg(long)]
    junit: Option<PathBuf>,
    /// Write a Markdown table here (for a CI job summary).
    #[arg(long)]
    summary_md: Option<PathBuf>,
    /// Store every checked value here (CSV), for later runs' --baseline.
    #[arg(long)]
    save_baseline: Option<PathBuf>,
    /// Fail values that regressed against this baseline by more than --tolerance.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// Allowed change from the baseline: a percentage of the baseline value (`10%`) or an
    /// amount in the quantity's SI unit (`0.0001`).
    #[arg(long, default_value = "10%", requires = "baseline")]
    tolerance: String,
    /// Run only the scenes k with k mod N = K − 1 (sorted by path), as `K/N`; `slurm` takes
    /// K and N from a Slurm job array's task (SLURM_ARRAY_TASK_ID, _MIN, _COUNT).
    #[arg(long, value_name = "K/N|slurm")]
    shard: Option<String>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Keep each scene's files (per-step CSV, summary, recording) in OUT/SCENE/.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
pub struct TestMergeArgs {
    /// The shards' JUnit reports (`fulcrum test --shard K/N --junit FILE`, every K once).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// The joined JUnit XML report.
    #[arg(long)]
    junit: PathBuf,
    /// Also write a Markdown table of every case here (for a CI job summary).
    #[arg(long)]
    summary_md: Option<PathBuf>,
}

pub fn test_merge(args: TestMergeArgs) -> Result<()> {
    fulcrum_experiments::writers::guard_inputs(args.inputs.iter().map(|p| p.as_path()));
    for (option, p) in [
        ("--junit", Some(&args.junit)),
        ("--summary-md", args.summary_md.as_ref()),
    ] {
        if let Some(p) = p {
            fulcrum_experiments::writers::writable_file_for(option, p)?;
        }
    }
    let merged = merge_junit(&args.inputs)?;
    fulcrum_experiments::writers::write_atomically(&args.junit, &merged.xml)?;
    outln!(
        "{} shards, {} scenes -> {} (JUnit XML)",
        merged.shards,
        merged.scenes,
        args.junit.display()
    );
    if let Some(p) = &args.summary_md {
        fulcrum_experiments::writers::write_atomically(p, merged.markdown.as_bytes())?;
        outln!("-> {} (Markdown summary)", p.display());
    }
    let t = merged.tally;
    outln!("{}", t.describe(merged.scenes));
    if t.errors > 0 {
        bail!(
            "{} expectations could not be checked (a scene did not run)",
            t.errors
        );
    }
    verdict(&t, false)
}

/// The exit of a report's tally once it could run: 4 when something was not checked
/// (`interrupted`, or skipped cases), 3 when an expectation failed, else 0.
fn verdict(t: &Tally, interrupted: bool) -> Result<()> {
    if t.skipped > 0 || interrupted {
        return Err(Verdict {
            code: EXIT_INTERRUPTED,
            message: format!("interrupted: {} expectations not checked", t.skipped),
        }
        .into());
    }
    if t.failed > 0 {
        return Err(Verdict {
            code: EXIT_EXPECTATION_FAILED,
            message: format!("{} of {} expectations failed", t.failed, t.total()),
        }
        .into());
    }
    Ok(())
}

pub fn test(args: TestArgs) -> Result<()> {
    let shard = args.shard.as_deref().map(Shard::from_arg).transpose()?;
    if args.threads == Some(0) || args.threads.is_some_and(|t| t > 1024) {
        bail!(
            "--threads = {} is invalid: it must be in [1, 1024]",
            args.threads.unwrap_or(0)
        );
    }
    let tolerance = Tolerance::parse(&args.tolerance)?;
    // Read before anything runs: a bad baseline is an error up front, not after the runs.
    let baseline = args.baseline.as_deref().map(Baseline::load).transpose()?;
    let scenes = scenes_to_test(&args)?;
    let interrupted = crate::util::interrupt_flag()?;
    let bar = crate::util::progress(0, "{percent}% of the scenes' steps");
    let options = TestOptions {
        threads: args.threads,
        shard,
    };
    let started = std::time::Instant::now();
    let results = run_scene_tests(
        &scenes,
        &options,
        args.out.as_deref(),
        &interrupted,
        |steps| bar.set_length(steps),
        |done| bar.inc(done),
    )?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();
    let cases = report_cases(&results, baseline.as_ref().map(|b| (b, tolerance)));
    print_scenes(&results);
    if let (Some(_), Some(path)) = (&baseline, &args.baseline) {
        for line in baseline_lines(&cases, path, tolerance) {
            outln!("{line}");
        }
    }
    write_reports(&args, shard, &scenes, &cases, &results)?;
    let cut_short = interrupted.load(Ordering::SeqCst)
        || results
            .iter()
            .any(|r| matches!(r.outcome, SceneOutcome::Interrupted));
    save_baseline(&args, shard, &results, cut_short)?;
    let t = Tally::of(&cases);
    outln!("\n{} ({elapsed:.1} s)", t.describe(results.len()));
    if t.errors > 0 {
        bail!(
            "{} of {} scenes could not run (see above)",
            results
                .iter()
                .filter(|r| matches!(r.outcome, SceneOutcome::Error(_)))
                .count(),
            results.len()
        );
    }
    verdict(&t, interrupted.load(Ordering::SeqCst))
}

/// The scenes under `args.paths` (an error when there is none), guarded against the reports,
/// whose folders are checked writable before the runs.
fn scenes_to_test(args: &TestArgs) -> Result<Vec<PathBuf>> {
    let scenes = find_scenes(&args.paths)?;
    // No report may replace a scene under test or the baseline being read.
    fulcrum_experiments::writers::guard_inputs(
        scenes
            .iter()
            .map(|s| s.as_path())
            .chain(args.baseline.as_deref()),
    );
    if scenes.is_empty() {
        bail!(
            "no scene with [[expect]] tables under {}",
            args.paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    // The reports' folders exist and are writable before the runs.
    for (option, p) in [
        ("--junit", &args.junit),
        ("--summary-md", &args.summary_md),
        ("--save-baseline", &args.save_baseline),
    ] {
        if let Some(p) = p {
            fulcrum_experiments::writers::writable_file_for(option, p)?;
        }
    }
    Ok(scenes)
}

/// Each scene's heading and table of checks (an error on stderr).
fn print_scenes(results: &[SceneResult]) {
    for r in results {
        let heading = scene_heading(r);
        match &r.outcome {
            SceneOutcome::Ran(s) => {
                outln!("{heading}");
                crate::util::print_checks(&s.checks);
            }
            SceneOutcome::Error(_) => errln!("{heading}"),
            SceneOutcome::Interrupted => outln!("{heading}"),
        }
    }
}

/// The JUnit XML and Markdown reports asked for (a shard's JUnit report says which it is).
fn write_reports(
    args: &TestArgs,
    shard: Option<Shard>,
    scenes: &[PathBuf],
    cases: &[ReportCase<'_>],
    results: &[SceneResult],
) -> Result<()> {
    if let Some(p) = &args.junit {
        let place = match shard {
            Some(shard) => Some(JunitShard {
                shard,
                scenes: scenes.len(),
                run: scenes_id(scenes)?,
            }),
            None => None,
        };
        fulcrum_experiments::writers::write_atomically(p, &junit_xml(cases, results, place))?;
        outln!("-> {} (JUnit XML)", p.display());
    }
    if let Some(p) = &args.summary_md {
        fulcrum_experiments::writers::write_atomically(
            p,
            summary_markdown(cases, results).as_bytes(),
        )?;
        outln!("-> {} (Markdown summary)", p.display());
    }
    Ok(())
}

/// `--save-baseline`: every checked value, unless the run was `cut_short` (a shard adds its
/// scenes to the file and keeps the other shards' rows).
fn save_baseline(
    args: &TestArgs,
    shard: Option<Shard>,
    results: &[SceneResult],
    cut_short: bool,
) -> Result<()> {
    let Some(p) = &args.save_baseline else {
        return Ok(());
    };
    if cut_short {
        outln!(
            "-> {} not written: the run was interrupted (a baseline holds every scene's values)",
            p.display()
        );
        return Ok(());
    }
    let keep = match (&shard, p.exists()) {
        (Some(_), true) => Some(Baseline::load(p)?),
        _ => None,
    };
    let n = Baseline::save(p, results, keep.as_ref())?;
    outln!("-> {} (baseline, {n} values)", p.display());
    Ok(())
}
