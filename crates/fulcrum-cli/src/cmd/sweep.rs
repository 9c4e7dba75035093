//! `fulcrum sweep` and `fulcrum sweep-merge`.

use crate::util::progress_bar;
use anyhow::{Context, Result, bail};
use clap::Args;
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
    let owned = plan.runs_of(shard).len();
    outln!(
        "{}: {} points × {} seeds = {} runs{} (checked in {:.2} s)",
        plan.name,
        plan.points.len(),
        plan.seeds.len(),
        plan.runs(),
        shard.map_or(String::new(), |s| format!(
            ", shard {}/{}: {owned} of them",
            s.index, s.count
        )),
        planned.elapsed().as_secs_f64()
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
    let wall = started.elapsed().as_secs_f64();
    let ran = outcome.ran;
    outln!(
        "{} runs in {:.2} s ({:.2} runs/s, {:.0}× real time over all cores){}",
        ran,
        wall,
        ran as f64 / wall,
        outcome.simulated / wall,
        if outcome.resumed > 0 {
            format!("; {} kept from the interrupted sweep", outcome.resumed)
        } else {
            String::new()
        }
    );
    if interrupted.load(Ordering::SeqCst) {
        // Not 0: the sweep's CSV is not there yet. A batch scheduler sees the job as failed
        // (a dependent merge does not start), and the same command with --resume finishes it.
        return Err(crate::util::Verdict {
            code: crate::util::EXIT_INTERRUPTED,
            message: format!(
                "interrupted: {ran} runs finished now, {} in all, are in {}; run again with --resume",
                outcome.resumed + ran,
                outcome.csv.display()
            ),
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
    let mut quantities: Vec<&str> = Vec::new();
    for c in &cells {
        if !quantities.contains(&c.quantity.as_str()) {
            quantities.push(&c.quantity);
        }
    }
    for q in quantities {
        let (unit, scale) = match q.rsplit('_').next() {
            Some("m") => ("mm", 1e3),
            Some("s") => ("s", 1.0),
            _ => ("N", 1.0),
        };
        let mut labels: Vec<&str> = Vec::new();
        let mut points: Vec<&Vec<String>> = Vec::new();
        for c in cells.iter().filter(|c| c.quantity == q) {
            if !labels.contains(&c.estimator.as_str()) {
                labels.push(&c.estimator);
            }
            if !points.contains(&&c.values) {
                points.push(&c.values);
            }
        }
        outln!("\n{q} ({unit}, mean ± std over seeds)");
        out!("{:>28}", params.join(" "));
        for l in &labels {
            out!(" {l:>20}");
        }
        outln!();
        for v in points {
            out!("{:>28}", v.join(" "));
            for l in &labels {
                match cells
                    .iter()
                    .find(|c| c.quantity == q && &c.estimator == l && &c.values == v)
                {
                    Some(c) => out!(
                        " {:>20}",
                        format!("{:.3} ± {:.3}", c.spread.mean * scale, c.spread.std * scale)
                    ),
                    None => out!(" {:>20}", "-"),
                }
            }
            outln!();
        }
    }
    if plots {
        let dir = csv.parent().unwrap_or_else(|| std::path::Path::new("."));
        let files = plot_sweep_cells(dir, name, &params, &cells)?;
        // A figure draws a quantity against a number: a parameter whose values are not numbers
        // (`--set-file body_wall=soft.toml,stiff.toml`) has none, and says why.
        let textual: Vec<&str> = params
            .iter()
            .enumerate()
            .filter(|(k, _)| cells.iter().any(|c| c.values[*k].parse::<f64>().is_err()))
            .map(|(_, p)| p.as_str())
            .collect();
        if files.is_empty() && !textual.is_empty() {
            outln!(
                "\nno plot: a plot draws a quantity against a numeric parameter, and {} took values that are not numbers (the table above compares them)",
                textual.join(", ")
            );
        } else {
            outln!("\n{} plots -> {}", files.len(), dir.display());
        }
    }
    outln!("-> {}", csv.display());
    Ok(())
}
