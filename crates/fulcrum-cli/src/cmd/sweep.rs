//! `fulcrum sweep` and `fulcrum sweep-merge`.

use crate::util::progress_bar;
use anyhow::{Context, Result, bail};
use clap::Args;
use fulcrum_experiments::scene_sweep::{plots_line, sweep_table};
use fulcrum_experiments::{
    Shard, SweepRun, SweepSpec, SweptParameter, merge_shards, plan_sweep, plot_sweep_cells,
    run_scene_sweep, summarise_sweep,
};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

#[derive(Args)]
pub struct SweepArgs {
    /// The scene file (or give a `[sweep]` file with --config).
    #[arg(required_unless_present = "config")]
    scene: Option<PathBuf>,
    /// A `[sweep]` TOML file: scene, seeds, duration, and a `[sweep.set]` table of
    /// `"dotted.path" = [values]`.
    #[arg(long, conflicts_with = "scene")]
    config: Option<PathBuf>,
    /// A swept parameter: a dotted path into the scene and its values,
    /// e.g. `--set body_wall.lateral.stiffness=200,500,1000` (repeat for a grid).
    #[arg(long = "set", value_name = "PATH=V1,V2,...")]
    set: Vec<String>,
    /// A swept table, each value read from a TOML file: e.g. `--set-file
    /// body_wall=scenes/walls/soft.toml,scenes/walls/stiff.toml` (the CSV names each by its
    /// file stem).
    #[arg(long = "set-file", value_name = "PATH=FILE1,FILE2,...")]
    set_file: Vec<String>,
    /// Seeds per point of the grid.
    #[arg(long)]
    seeds: Option<usize>,
    /// Simulated seconds per run (default: the scene's duration).
    #[arg(long)]
    duration: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Run only the K-th of N disjoint parts (1-based), e.g. `--shard 2/8`; `--shard slurm`
    /// takes K and N from a Slurm job array's task (SLURM_ARRAY_TASK_ID, _MIN, _COUNT).
    #[arg(long, value_name = "K/N|slurm")]
    shard: Option<String>,
    /// Keep the finished runs of an interrupted sweep into the same folder; run the rest.
    #[arg(long)]
    resume: bool,
    /// Start afresh in a folder that holds an interrupted sweep's partial file (its finished
    /// runs are dropped).
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    /// Do not draw the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args)]
pub struct SweepMergeArgs {
    /// The shards' CSVs (`<scene>-shard-K-of-N.csv`).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// The merged CSV.
    #[arg(long)]
    output: PathBuf,
    /// Do not draw the PNG plots (beside the output).
    #[arg(long)]
    no_plots: bool,
}

pub fn sweep(args: SweepArgs) -> Result<()> {
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("--threads")?;
    }
    let spec = spec_of(&args)?;
    // No output of the sweep may replace its scene or its configuration.
    fulcrum_experiments::writers::guard_inputs(
        args.config
            .as_deref()
            .into_iter()
            .chain(std::iter::once(spec.scene.as_path())),
    );
    let shard = args.shard.as_deref().map(Shard::from_arg).transpose()?;
    let planned = Instant::now();
    let plan = plan_sweep(&spec)?;
    // Nor a file a point reads (its URDF, a table wall's curve, a mesh: `--set-file`'s too).
    let read: std::collections::BTreeSet<&std::path::Path> = plan
        .points
        .iter()
        .flat_map(|p| p.scene.inputs())
        .map(|p| p.as_path())
        .collect();
    fulcrum_experiments::writers::guard_inputs(read);
    let owned = plan.runs_of(shard).len();
    outln!(
        "{}",
        plan.summary_line(shard, owned, planned.elapsed().as_secs_f64())
    );
    let interrupted = crate::util::interrupt_flag()?;
    let bar = progress_bar(owned);
    let started = Instant::now();
    let outcome = run_scene_sweep(
        &plan,
        &SweepRun {
            out: args.out.clone(),
            shard,
            resume: args.resume,
            overwrite: args.overwrite,
        },
        || bar.inc(1),
        || interrupted.load(Ordering::SeqCst),
    )?;
    bar.finish_and_clear();
    outln!("{}", outcome.summary_line(started.elapsed().as_secs_f64()));
    if interrupted.load(Ordering::SeqCst) {
        // Not 0: the sweep's CSV is not there yet. A batch scheduler sees the job as failed
        // (a dependent merge does not start), and the same command with --resume finishes it.
        return Err(crate::util::Verdict {
            code: crate::util::EXIT_INTERRUPTED,
            message: outcome.interrupted_message(),
        }
        .into());
    }
    report_sweep(&outcome.csv, &plan.name, !args.no_plots && shard.is_none())
}

pub fn sweep_merge(args: SweepMergeArgs) -> Result<()> {
    fulcrum_experiments::writers::guard_inputs(args.inputs.iter().map(|p| p.as_path()));
    let runs = merge_shards(&args.inputs, &args.output)?;
    outln!(
        "{} shards, {runs} runs -> {}",
        args.inputs.len(),
        args.output.display()
    );
    let name = args
        .output
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
    report_sweep(&args.output, &name, !args.no_plots)
}

/// The terminal summary of a sweep CSV (mean ± std over seeds per point and estimator) and its
/// plots.
pub fn report_sweep(csv: &std::path::Path, name: &str, plots: bool) -> Result<()> {
    let (params, cells) = summarise_sweep(csv)?;
    for line in sweep_table(&params, &cells) {
        outln!("{line}");
    }
    if plots {
        let dir = csv.parent().unwrap_or_else(|| std::path::Path::new("."));
        let files = plot_sweep_cells(dir, name, &params, &cells)?;
        outln!("{}", plots_line(&params, &cells, &files, dir));
    }
    outln!("-> {}", csv.display());
    Ok(())
}

/// The sweep of the flags: a `--config` file's or the scene's, with the flags' parameters,
/// seeds and duration.
fn spec_of(args: &SweepArgs) -> Result<SweepSpec> {
    let mut spec = match (&args.config, &args.scene) {
        (Some(c), _) => SweepSpec::from_file(c)?,
        (None, Some(s)) => SweepSpec {
            scene: s.clone(),
            seeds: 1,
            duration: None,
            set: Vec::new(),
        },
        (None, None) => bail!("give a scene or --config"),
    };
    for s in &args.set {
        spec.set.push(SweptParameter::parse(s)?);
    }
    for s in &args.set_file {
        spec.set.push(SweptParameter::parse_files(s)?);
    }
    if let Some(n) = args.seeds {
        spec.seeds = n;
    }
    if args.duration.is_some() {
        spec.duration = args.duration;
    }
    Ok(spec)
}
