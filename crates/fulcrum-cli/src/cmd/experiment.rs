//! `fulcrum experiment …`: the paper's experiments, each its own subcommand with its own flags.

use crate::util::{estimators_from, progress_bar};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use fulcrum_experiments::stats::Spread;
use fulcrum_experiments::{
    ExperimentError, HapticParams, MovingFulcrumParams, OutputOptions, SweepKind, SweepParams,
    Traces, read_toml, run_haptic_wall, run_moving_fulcrum, run_sweep,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `fulcrum experiment`.
#[derive(Args)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    which: Experiment,
}

#[derive(Subcommand)]
enum Experiment {
    /// Fig. 3a: fulcrum error against Gaussian orientation noise.
    Noise(SweepArgs),
    /// Fig. 3b: fulcrum error against quantization of the gimbal angles.
    Quantization(SweepArgs),
    /// Fig. 3c/3d: the fulcrum moves 5 cm while the instrument is held still.
    MovingFulcrum(MovingArgs),
    /// Fig. 3e/3f: simulated subjects slide the tip over a haptic wall rendered at six tips.
    HapticWall(HapticArgs),
    /// Every figure, each into its own folder under --out.
    All(AllArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum TraceChoice {
    /// No per-step traces.
    None,
    /// The first seed of every level (default).
    FirstSeed,
    /// Every run.
    All,
}

/// Flags every experiment takes.
#[derive(Args, Clone)]
struct CommonArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Base seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Which runs write a per-step CSV trace and its sidecar TOML.
    #[arg(long, value_enum, default_value = "first-seed")]
    traces: TraceChoice,
    /// Do not draw the PNG figures.
    #[arg(long)]
    no_plots: bool,
    /// Record each traced run (see --traces; haptic-wall: each trial of the traced subjects) to
    /// rerun, `runs/<name>.rrd`.
    #[arg(long)]
    rrd: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args, Clone)]
struct SweepArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Runs per level.
    #[arg(long)]
    seeds: Option<usize>,
    /// Levels to sweep, degrees: σ for noise, the step for quantization (comma-separated).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    levels_deg: Option<Vec<f64>>,
    /// Simulated seconds per run.
    #[arg(long)]
    duration: Option<f64>,
    /// Start of the window over which errors are summarised, s.
    #[arg(long)]
    window_start: Option<f64>,
    /// Estimator configuration (TOML with an `[estimators]` table) replacing the paper's set
    /// (the EKF's σα still follows the injected noise, as in the paper).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Every parameter from a file (a params.toml written by an earlier run); flags override it.
    #[arg(long)]
    params: Option<PathBuf>,
}

#[derive(Args, Clone)]
struct MovingArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Runs.
    #[arg(long)]
    seeds: Option<usize>,
    /// Orientation noise σ, degrees.
    #[arg(long, allow_negative_numbers = true)]
    noise_std_deg: Option<f64>,
    /// Simulated seconds per run.
    #[arg(long)]
    duration: Option<f64>,
    /// Estimator configuration (TOML with an `[estimators]` table) replacing the paper's set;
    /// its EKF σα is used as given.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Every parameter from a file (a params.toml written by an earlier run); flags override it.
    #[arg(long)]
    params: Option<PathBuf>,
}

#[derive(Args, Clone)]
struct HapticArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Simulated subjects.
    #[arg(long)]
    subjects: Option<usize>,
    /// Repetitions per subject and tip.
    #[arg(long)]
    repetitions: Option<usize>,
    /// The base scene with the wall and the nominal subject (default: scenes/haptic-wall.toml).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Every parameter from a file (a params.toml written by an earlier run); flags override it.
    #[arg(long)]
    params: Option<PathBuf>,
}

#[derive(Args, Clone)]
struct AllArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Runs per level (noise, quantization) or in all (moving-fulcrum).
    #[arg(long)]
    seeds: Option<usize>,
    /// Estimator configuration for the kinematic experiments (noise, quantization,
    /// moving-fulcrum); the haptic wall takes its estimators from its scene.
    #[arg(long)]
    config: Option<PathBuf>,
}

/// What every experiment shares: the output folder, the parameters (a params.toml written by an
/// earlier run, or the paper's; the flags then override them), and around the runs a progress bar
/// and the line that says what ran, how long it took and where it went.
struct Prologue<P> {
    out: OutputOptions,
    params: P,
    started: Instant,
}

impl<P: serde::de::DeserializeOwned> Prologue<P> {
    /// The output of `common` in `dir`, and the parameters from `file` or `paper`.
    fn begin(
        common: &CommonArgs,
        dir: &Path,
        file: Option<&Path>,
        paper: impl FnOnce() -> P,
    ) -> Result<Self> {
        let out = output(common, dir)?;
        let started = Instant::now();
        let params = match file {
            Some(path) => read_toml::<P>(path)?,
            None => paper(),
        };
        Ok(Self {
            out,
            params,
            started,
        })
    }

    /// Runs `go` with a bar over `runs` runs, then says `what` ran for `name`.
    fn run<R>(
        &self,
        name: &str,
        runs: usize,
        what: &str,
        go: impl FnOnce(&P, &OutputOptions, &(dyn Fn() + Sync)) -> Result<R, ExperimentError>,
    ) -> Result<R> {
        let bar = progress_bar(runs);
        let result = go(&self.params, &self.out, &|| bar.inc(1))?;
        bar.finish_and_clear();
        outln!(
            "{name}: {what} in {:.2} s -> {}",
            self.started.elapsed().as_secs_f64(),
            self.out.dir.display()
        );
        Ok(result)
    }
}

fn output(common: &CommonArgs, dir: &Path) -> Result<OutputOptions> {
    let out = OutputOptions {
        dir: dir.to_owned(),
        traces: match common.traces {
            TraceChoice::None => Traces::None,
            TraceChoice::FirstSeed => Traces::FirstSeed,
            TraceChoice::All => Traces::All,
        },
        plots: !common.no_plots,
        rrd: common.rrd,
    };
    if common.rrd && out.traces == Traces::None {
        bail!("--rrd records the traced runs: it needs --traces first-seed or all");
    }
    Ok(out)
}

/// `fulcrum experiment …`.
pub fn experiment(args: ExperimentArgs) -> Result<()> {
    let common = match &args.which {
        Experiment::Noise(a) | Experiment::Quantization(a) => &a.common,
        Experiment::MovingFulcrum(a) => &a.common,
        Experiment::HapticWall(a) => &a.common,
        Experiment::All(a) => &a.common,
    };
    if let Some(n) = common.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("--threads")?;
    }
    match args.which {
        Experiment::Noise(a) => sweep(SweepKind::Noise, &a, &a.common.out),
        Experiment::Quantization(a) => sweep(SweepKind::Quantization, &a, &a.common.out),
        Experiment::MovingFulcrum(a) => moving(&a, &a.common.out),
        Experiment::HapticWall(a) => haptic(&a, &a.common.out),
        Experiment::All(a) => {
            let sweep_args = SweepArgs {
                common: a.common.clone(),
                seeds: a.seeds,
                levels_deg: None,
                duration: None,
                window_start: None,
                config: a.config.clone(),
                params: None,
            };
            sweep(SweepKind::Noise, &sweep_args, &a.common.out.join("noise"))?;
            sweep(
                SweepKind::Quantization,
                &sweep_args,
                &a.common.out.join("quantization"),
            )?;
            let moving_args = MovingArgs {
                common: a.common.clone(),
                seeds: a.seeds,
                noise_std_deg: None,
                duration: None,
                config: a.config.clone(),
                params: None,
            };
            moving(&moving_args, &a.common.out.join("moving-fulcrum"))?;
            let haptic_args = HapticArgs {
                common: a.common.clone(),
                subjects: None,
                repetitions: None,
                scene: None,
                params: None,
            };
            haptic(&haptic_args, &a.common.out.join("haptic-wall"))
        }
    }
}

fn sweep(kind: SweepKind, args: &SweepArgs, dir: &Path) -> Result<()> {
    let mut run = Prologue::begin(&args.common, dir, args.params.as_deref(), || {
        SweepParams::paper(kind)
    })?;
    let p = &mut run.params;
    if p.kind != kind {
        bail!(
            "{}: kind = {:?} does not match the experiment `{}`",
            args.params
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string()),
            p.kind.name(),
            kind.name()
        );
    }
    if let Some(v) = args.levels_deg.clone() {
        p.levels_deg = v;
    }
    if let Some(v) = args.seeds {
        p.seeds = v;
    }
    if let Some(v) = args.common.seed {
        p.base_seed = v;
    }
    if let Some(v) = args.duration {
        p.duration = v;
    }
    if let Some(v) = args.window_start {
        p.window_start = v;
    }
    if let Some(c) = &args.config {
        p.estimators = estimators_from(c)?;
    }
    p.validate()?;
    let runs = p.levels_deg.len() * p.seeds;
    let what = format!("{runs} runs of {} s", p.duration);
    let result = run.run(kind.name(), runs, &what, |p, out, tick| {
        run_sweep(p, Some(out), tick)
    })?;
    let p = &run.params;
    out!("{:>8}", "level°");
    for l in &result.labels {
        out!(" {l:>20}");
    }
    outln!("   (mean ± std of the fulcrum error over seeds, mm)");
    for &level in &p.levels_deg {
        out!("{level:>8.3}");
        for l in &result.labels {
            match result.stat(l, level) {
                Some(s) => out!(
                    " {:>20}",
                    format!("{:.3} ± {:.3}", s.mean_error_m * 1e3, s.std_error_m * 1e3)
                ),
                None => out!(" {:>20}", "-"),
            }
        }
        outln!();
    }
    Ok(())
}

fn haptic(args: &HapticArgs, dir: &Path) -> Result<()> {
    let mut run = Prologue::begin(
        &args.common,
        dir,
        args.params.as_deref(),
        HapticParams::default,
    )?;
    let p = &mut run.params;
    if let Some(v) = args.subjects {
        p.subjects = v;
    }
    if let Some(v) = args.repetitions {
        p.repetitions = v;
    }
    if let Some(v) = args.common.seed {
        p.seed = v;
    }
    if let Some(v) = &args.scene {
        p.scene = v.clone();
    }
    p.base_scene()?;
    let trials = p.subjects * p.repetitions * p.tips.len();
    let what = format!(
        "{trials} trials ({} subjects × {} repetitions × {} tips)",
        p.subjects,
        p.repetitions,
        p.tips.len()
    );
    let result = run.run("haptic-wall", trials, &what, |p, out, tick| {
        run_haptic_wall(p, Some(out), tick)
    })?;
    let p = &run.params;
    outln!(
        "{:>16} {:>12} {:>12} {:>12} {:>10} {:>14}",
        "tip",
        "median mm",
        "min mm",
        "max mm",
        "unsafe",
        "penetr. mm"
    );
    for t in &p.tips {
        let d = Spread::of(result.distances(t));
        let rows: Vec<_> = result.trials.iter().filter(|r| &r.tip == t).collect();
        let unsafe_stops = rows.iter().filter(|r| r.stop == "unsafe").count();
        let pen = Spread::of(rows.iter().map(|r| r.penetration_mean_m));
        outln!(
            "{:>16} {:>12.1} {:>12.1} {:>12.1} {:>10} {:>14.3}",
            t,
            result.median_distance(t) * 1e3,
            d.min * 1e3,
            d.max * 1e3,
            format!("{unsafe_stops}/{}", rows.len()),
            pen.mean * 1e3
        );
    }
    Ok(())
}

fn moving(args: &MovingArgs, dir: &Path) -> Result<()> {
    let mut run = Prologue::begin(
        &args.common,
        dir,
        args.params.as_deref(),
        MovingFulcrumParams::default,
    )?;
    let p = &mut run.params;
    if let Some(v) = args.seeds {
        p.seeds = v;
    }
    if let Some(v) = args.common.seed {
        p.base_seed = v;
    }
    if let Some(v) = args.noise_std_deg {
        p.noise_std_deg = v;
    }
    if let Some(v) = args.duration {
        p.duration = v;
    }
    if let Some(c) = &args.config {
        p.estimators = estimators_from(c)?;
        // The configuration's σα is the user's choice: honour it.
        p.ekf_matched_noise = false;
    }
    p.validate()?;
    let (runs, what) = (p.seeds, format!("{} runs of {} s", p.seeds, p.duration));
    let result = run.run("moving-fulcrum", runs, &what, |p, out, tick| {
        run_moving_fulcrum(p, Some(out), tick)
    })?;
    outln!(
        "{:>16} {:>14} {:>14} {:>16} {:>14} {:>14}",
        "estimator",
        "before mm",
        "hold max mm",
        "late hold mm",
        "end mm",
        "recovery s"
    );
    for l in &result.first_run.labels {
        let col = |f: fn(&fulcrum_experiments::moving::MovingRow) -> f64| {
            Spread::of(result.rows_of(l).map(f)).mean
        };
        outln!(
            "{:>16} {:>14.3} {:>14.3} {:>16.3} {:>14.3} {:>14.3}",
            l,
            col(|r| r.before_mean_error_m) * 1e3,
            col(|r| r.hold_max_error_m) * 1e3,
            col(|r| r.late_hold_mean_error_m) * 1e3,
            col(|r| r.end_mean_error_m) * 1e3,
            col(|r| r.recovery_time_s),
        );
    }
    Ok(())
}
