//! `fulcrum`: the paper's experiments and the estimators over recorded streams, headless.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use fulcrum_experiments::replay::EstimateConfigFile;
use fulcrum_experiments::stats::Spread;
use fulcrum_experiments::{
    HapticParams, MovingFulcrumParams, OutputOptions, RunOptions, RunOutputs, Shard, SummaryWindow,
    SweepKind, SweepParams, SweepRun, SweepSpec, SweptParameter, Traces, merge_shards, plan_sweep,
    plot_sweep_cells, read_toml, replay_csv, run_haptic_wall, run_moving_fulcrum, run_scene,
    run_scene_sweep, run_sweep, summarise_sweep,
};
use fulcrum_record::{RecordOptions, RrdTarget, rrd_path};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "fulcrum",
    version,
    about = "Fulcrum and tip estimation for robotic MIS: experiments and replay"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one of the paper's simulation experiments (Fig. 3a-d).
    Experiment(ExperimentArgs),
    /// Run the estimators over a recorded measurement stream (CSV) and write their estimates.
    Estimate(EstimateArgs),
    /// Run a scene headless: the physics world with the estimators in the loop.
    Run(RunArgs),
    /// Validate a scene (and its URDF) without running it.
    CheckScene(CheckSceneArgs),
    /// Run one scene over a grid of parameters × seeds, in parallel, into one tidy CSV.
    Sweep(SweepArgs),
    /// Join the CSVs of a sweep's shards into the file one machine would have written.
    SweepMerge(SweepMergeArgs),
    /// The performance report: estimator steps, a physics step, real-time factors, sweep
    /// throughput (median and spread of repeated rounds; run it with --release).
    Bench(BenchArgs),
}

#[derive(Args)]
struct BenchArgs {
    /// Rounds of each measurement.
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    /// The default scene.
    #[arg(long, default_value = "scenes/circle.toml")]
    scene: PathBuf,
    /// Simulated seconds of each real-time-factor run.
    #[arg(long, default_value_t = 10.0)]
    scene_seconds: f64,
}

#[derive(Args)]
struct SweepArgs {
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
    /// Seeds per point of the grid.
    #[arg(long)]
    seeds: Option<usize>,
    /// Simulated seconds per run (default: the scene's duration).
    #[arg(long)]
    duration: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Run only the K-th of N disjoint parts (1-based), e.g. `--shard 2/8` for a batch array.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Keep the finished runs of an interrupted sweep into the same folder; run the rest.
    #[arg(long)]
    resume: bool,
    /// Do not draw the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args)]
struct SweepMergeArgs {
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

#[derive(Args)]
struct RunArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// Output folder (created if missing): `<scene>.csv` per step, `<scene>-summary.csv`, and
    /// the recording `<scene>.rrd`.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Simulated seconds (default: the scene's duration; a hand may end the run sooner).
    #[arg(long)]
    duration: Option<f64>,
    /// Pace the loop to the wall clock (1 kHz for dt = 1 ms), e.g. for a live hand.
    #[arg(long)]
    realtime: bool,
    /// Do not write the per-step CSV (the summary is still written).
    #[arg(long)]
    no_csv: bool,
    /// Do not record to rerun.
    #[arg(long, conflicts_with_all = ["rrd", "spawn", "connect"])]
    no_rrd: bool,
    /// Write the recording here instead of `<out>/<scene>.rrd`.
    #[arg(long, conflicts_with_all = ["spawn", "connect"])]
    rrd: Option<PathBuf>,
    /// Stream to a rerun viewer spawned for the run (needs `rerun` on the PATH).
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Stream to a running rerun viewer (optionally at this gRPC URL).
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    connect: Option<String>,
    /// Rate of the recorded 3D scene, Hz.
    #[arg(long, default_value_t = 50.0)]
    rrd_3d_hz: f64,
}

#[derive(Args)]
struct CheckSceneArgs {
    /// The scene file (TOML).
    scene: PathBuf,
}

#[derive(Clone, Copy, ValueEnum)]
enum ExperimentName {
    /// Fig. 3a: fulcrum error against Gaussian orientation noise.
    Noise,
    /// Fig. 3b: fulcrum error against orientation quantization.
    Quantization,
    /// Fig. 3c/d: the fulcrum moves 5 cm while the instrument is held still.
    MovingFulcrum,
    /// Fig. 3e/f: simulated subjects slide the tip over a haptic virtual wall rendered at six
    /// tip estimates.
    HapticWall,
    /// All four, each into its own sub-folder of --out.
    All,
}

#[derive(Clone, Copy, ValueEnum)]
enum TraceChoice {
    /// No traces.
    None,
    /// The first seed of each level.
    FirstSeed,
    /// Every run.
    All,
}

#[derive(Args)]
struct ExperimentArgs {
    /// Which experiment.
    name: ExperimentName,
    /// Output folder (created if missing).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Runs per level (noise, quantization) or in all (moving-fulcrum).
    #[arg(long)]
    seeds: Option<usize>,
    /// Base seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Levels to sweep, degrees: σ for noise, the step for quantization (comma-separated).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    levels_deg: Option<Vec<f64>>,
    /// Orientation noise σ of moving-fulcrum, degrees.
    #[arg(long, allow_negative_numbers = true)]
    noise_std_deg: Option<f64>,
    /// Simulated seconds per run.
    #[arg(long)]
    duration: Option<f64>,
    /// Start of the window over which errors are summarised, s (noise, quantization).
    #[arg(long)]
    window_start: Option<f64>,
    /// Estimator configuration (TOML with an `[estimators]` table) replacing the paper's set.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Every parameter from a file (a params.toml written by an earlier run); flags override it.
    #[arg(long)]
    params: Option<PathBuf>,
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
    /// Simulated subjects (haptic-wall).
    #[arg(long)]
    subjects: Option<usize>,
    /// Repetitions per subject and tip (haptic-wall).
    #[arg(long)]
    repetitions: Option<usize>,
    /// The base scene with the wall and the nominal subject (haptic-wall; default:
    /// scenes/haptic-wall.toml).
    #[arg(long)]
    scene: Option<PathBuf>,
}

#[derive(Args)]
struct EstimateArgs {
    /// Input CSV with columns t, p_x, p_y, p_z, i_x, i_y, i_z (world frame, SI); empty = missing.
    #[arg(long)]
    input: PathBuf,
    /// Estimator configuration (TOML with an `[estimators]` table); the paper's defaults if omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output CSV (its folder must exist).
    #[arg(long)]
    output: PathBuf,
}

fn progress_bar(len: usize) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

fn estimators_from(path: &std::path::Path) -> Result<fulcrum_sim::EstimatorsConfig> {
    let file: EstimateConfigFile = read_toml(path)?;
    file.estimators
        .build()
        .with_context(|| format!("{}: invalid estimator configuration", path.display()))?;
    Ok(file.estimators)
}

fn experiment(args: ExperimentArgs) -> Result<()> {
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("--threads")?;
    }
    if !matches!(args.name, ExperimentName::All) {
        return experiment_one(args.name, &args, args.out.clone());
    }
    if args.levels_deg.is_some()
        || args.noise_std_deg.is_some()
        || args.window_start.is_some()
        || args.params.is_some()
        || args.duration.is_some()
    {
        bail!(
            "`experiment all` takes only --out, --seeds, --seed, --config and the output switches"
        );
    }
    for (name, dir) in [
        (ExperimentName::Noise, "noise"),
        (ExperimentName::Quantization, "quantization"),
        (ExperimentName::MovingFulcrum, "moving-fulcrum"),
        (ExperimentName::HapticWall, "haptic-wall"),
    ] {
        experiment_one(name, &args, args.out.join(dir))?;
    }
    Ok(())
}

fn experiment_one(name: ExperimentName, args: &ExperimentArgs, dir: PathBuf) -> Result<()> {
    let args = ExperimentArgs {
        name,
        out: dir,
        levels_deg: args.levels_deg.clone(),
        config: args.config.clone(),
        params: args.params.clone(),
        scene: args.scene.clone(),
        ..*args
    };
    let out = OutputOptions {
        dir: args.out.clone(),
        traces: match args.traces {
            TraceChoice::None => Traces::None,
            TraceChoice::FirstSeed => Traces::FirstSeed,
            TraceChoice::All => Traces::All,
        },
        plots: !args.no_plots,
        rrd: args.rrd,
    };
    if args.rrd && out.traces == Traces::None {
        bail!("--rrd records the traced runs: it needs --traces first-seed or all");
    }
    let started = Instant::now();
    match args.name {
        ExperimentName::Noise | ExperimentName::Quantization => {
            let kind = match args.name {
                ExperimentName::Noise => SweepKind::Noise,
                _ => SweepKind::Quantization,
            };
            if args.noise_std_deg.is_some() {
                bail!("--noise-std-deg applies to moving-fulcrum; sweep levels with --levels-deg");
            }
            let mut p = match &args.params {
                Some(path) => read_toml::<SweepParams>(path)?,
                None => SweepParams::paper(kind),
            };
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
            if let Some(v) = args.levels_deg {
                p.levels_deg = v;
            }
            if let Some(v) = args.seeds {
                p.seeds = v;
            }
            if let Some(v) = args.seed {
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
            let bar = progress_bar(p.levels_deg.len() * p.seeds);
            let result = run_sweep(&p, Some(&out), &|| bar.inc(1))?;
            bar.finish_and_clear();
            println!(
                "{}: {} runs of {} s in {:.2} s -> {}",
                kind.name(),
                p.levels_deg.len() * p.seeds,
                p.duration,
                started.elapsed().as_secs_f64(),
                out.dir.display()
            );
            print!("{:>8}", "level°");
            for l in &result.labels {
                print!(" {l:>20}");
            }
            println!("   (mean ± std of the fulcrum error over seeds, mm)");
            for &level in &p.levels_deg {
                print!("{level:>8.3}");
                for l in &result.labels {
                    match result.stat(l, level) {
                        Some(s) => print!(
                            " {:>20}",
                            format!("{:.3} ± {:.3}", s.mean_error_m * 1e3, s.std_error_m * 1e3)
                        ),
                        None => print!(" {:>20}", "-"),
                    }
                }
                println!();
            }
        }
        ExperimentName::All => unreachable!("expanded by experiment()"),
        ExperimentName::HapticWall => {
            if args.levels_deg.is_some()
                || args.window_start.is_some()
                || args.noise_std_deg.is_some()
                || args.duration.is_some()
                || args.config.is_some()
            {
                bail!(
                    "haptic-wall takes --subjects, --repetitions, --seed, --scene and --params (the scene sets the rest)"
                );
            }
            let mut p = match &args.params {
                Some(path) => read_toml::<HapticParams>(path)?,
                None => HapticParams::default(),
            };
            if let Some(v) = args.subjects {
                p.subjects = v;
            }
            if let Some(v) = args.repetitions {
                p.repetitions = v;
            }
            if let Some(v) = args.seed {
                p.seed = v;
            }
            if let Some(v) = &args.scene {
                p.scene = v.clone();
            }
            p.base_scene()?;
            let trials = p.subjects * p.repetitions * p.tips.len();
            let bar = progress_bar(trials);
            let result = run_haptic_wall(&p, Some(&out), || bar.inc(1))?;
            bar.finish_and_clear();
            println!(
                "haptic-wall: {trials} trials ({} subjects × {} repetitions × {} tips) in {:.2} s -> {}",
                p.subjects,
                p.repetitions,
                p.tips.len(),
                started.elapsed().as_secs_f64(),
                out.dir.display()
            );
            println!(
                "{:>16} {:>12} {:>12} {:>12} {:>10} {:>14}",
                "tip", "median mm", "min mm", "max mm", "unsafe", "penetr. mm"
            );
            for t in &p.tips {
                let d = Spread::of(result.distances(t));
                let rows: Vec<_> = result.trials.iter().filter(|r| &r.tip == t).collect();
                let unsafe_stops = rows.iter().filter(|r| r.stop == "unsafe").count();
                let pen = Spread::of(rows.iter().map(|r| r.penetration_mean_m));
                println!(
                    "{:>16} {:>12.1} {:>12.1} {:>12.1} {:>10} {:>14.3}",
                    t,
                    result.median_distance(t) * 1e3,
                    d.min * 1e3,
                    d.max * 1e3,
                    format!("{unsafe_stops}/{}", rows.len()),
                    pen.mean * 1e3
                );
            }
        }
        ExperimentName::MovingFulcrum => {
            if args.levels_deg.is_some() || args.window_start.is_some() {
                bail!("--levels-deg and --window-start apply to the noise and quantization sweeps");
            }
            let mut p = match &args.params {
                Some(path) => read_toml::<MovingFulcrumParams>(path)?,
                None => MovingFulcrumParams::default(),
            };
            if let Some(v) = args.seeds {
                p.seeds = v;
            }
            if let Some(v) = args.seed {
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
            let bar = progress_bar(p.seeds);
            let result = run_moving_fulcrum(&p, Some(&out), &|| bar.inc(1))?;
            bar.finish_and_clear();
            println!(
                "moving-fulcrum: {} runs of {} s in {:.2} s -> {}",
                p.seeds,
                p.duration,
                started.elapsed().as_secs_f64(),
                out.dir.display()
            );
            println!(
                "{:>16} {:>14} {:>14} {:>16} {:>14} {:>14}",
                "estimator", "before mm", "hold max mm", "late hold mm", "end mm", "recovery s"
            );
            for l in &result.first_run.labels {
                let col = |f: fn(&fulcrum_experiments::moving::MovingRow) -> f64| {
                    Spread::of(result.rows_of(l).map(f)).mean
                };
                println!(
                    "{:>16} {:>14.3} {:>14.3} {:>16.3} {:>14.3} {:>14.3}",
                    l,
                    col(|r| r.before_mean_error_m) * 1e3,
                    col(|r| r.hold_max_error_m) * 1e3,
                    col(|r| r.late_hold_mean_error_m) * 1e3,
                    col(|r| r.end_mean_error_m) * 1e3,
                    col(|r| r.recovery_time_s),
                );
            }
        }
    }
    Ok(())
}

fn estimate(args: EstimateArgs) -> Result<()> {
    let config = match &args.config {
        Some(c) => estimators_from(c)?,
        None => fulcrum_sim::EstimatorsConfig::default(),
    };
    let started = Instant::now();
    let s = replay_csv(&args.input, &config, &args.output)?;
    println!(
        "{} rows ({} skipped as missing or invalid) through {} in {:.3} s -> {}",
        s.rows,
        s.invalid,
        s.labels.join(", "),
        started.elapsed().as_secs_f64(),
        args.output.display()
    );
    Ok(())
}

fn run(args: RunArgs) -> Result<()> {
    if !(args.rrd_3d_hz > 0.0 && args.rrd_3d_hz.is_finite()) {
        bail!(
            "--rrd-3d-hz = {} is invalid: it must be > 0",
            args.rrd_3d_hz
        );
    }
    let scene_name = fulcrum_sim::scene::Scene::load(&args.scene)?.name_or(&args.scene);
    let rrd = if args.no_rrd {
        None
    } else if args.spawn {
        Some(RrdTarget::Spawn)
    } else if let Some(url) = &args.connect {
        Some(RrdTarget::Connect((!url.is_empty()).then(|| url.clone())))
    } else {
        Some(RrdTarget::File(
            args.rrd
                .clone()
                .unwrap_or_else(|| rrd_path(&args.out, &scene_name)),
        ))
    };
    let outputs = RunOutputs {
        dir: args.out.clone(),
        csv: !args.no_csv,
        rrd: rrd.clone(),
        record: RecordOptions {
            rate_3d_hz: args.rrd_3d_hz,
            ..RecordOptions::default()
        },
    };
    // Ctrl-C ends the run after the current step: the CSV and the recording keep every
    // finished step and stay valid.
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("installing the Ctrl-C handler")?;
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {percent}% simulated, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let options = RunOptions {
        duration: args.duration,
        realtime: args.realtime,
    };
    let summary = run_scene(&args.scene, &options, Some(&outputs), |done, total| {
        if done % 100 == 0 {
            bar.set_length(total);
            bar.set_position(done);
        }
        !interrupted.load(Ordering::SeqCst)
    })?;
    bar.finish_and_clear();
    println!(
        "{}: {:.1} s simulated in {:.2} s ({:.0}× real time, {:.1} µs per step), {} samples lost",
        summary.scene,
        summary.simulated,
        summary.wall_clock,
        summary.real_time_factor(),
        summary.wall_clock / summary.steps.max(1) as f64 * 1e6,
        summary.invalid_samples
    );
    if let Some(h) = &summary.hand {
        match (&h.stop, h.stop_time) {
            (Some(s), Some(t)) => println!("hand let go at {t:.3} s: {}", describe_stop(s)),
            _ => println!("the hand was still at work when the run ended"),
        }
        if let Some(d) = h.slide_distance {
            println!("tip travelled {:.1} mm over the wall", d * 1e3);
        }
        if let Some(l) = &h.live {
            println!(
                "live stream: {} datagrams, {} accepted, {} dropped ({} malformed, {} non-finite, {} out of order)",
                l.received,
                l.accepted,
                l.dropped(),
                l.malformed,
                l.non_finite,
                l.out_of_order
            );
        }
    }
    println!(
        "{} (after convergence), mm or N:",
        match summary.window {
            SummaryWindow::SecondHalf => "second half of the run",
            SummaryWindow::HandTask => "during the hand's task",
        }
    );
    println!(
        "{:>26} {:>16} {:>10} {:>10} {:>10}",
        "quantity", "estimator", "mean", "rms", "max"
    );
    for r in &summary.rows {
        let scale = if r.quantity.ends_with("_m") { 1e3 } else { 1.0 };
        println!(
            "{:>26} {:>16} {:>10.3} {:>10.3} {:>10.3}",
            r.quantity.trim_end_matches("_m").trim_end_matches("_n"),
            r.estimator,
            r.mean * scale,
            r.rms * scale,
            r.max * scale
        );
    }
    if interrupted.load(Ordering::SeqCst) {
        println!(
            "interrupted after {} steps: the files hold every finished step",
            summary.steps
        );
    }
    match &rrd {
        Some(RrdTarget::File(p)) => {
            println!("-> {} (recording {})", args.out.display(), p.display())
        }
        _ => println!("-> {}", args.out.display()),
    }
    Ok(())
}

fn sweep(args: SweepArgs) -> Result<()> {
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
    if let Some(n) = args.seeds {
        spec.seeds = n;
    }
    if args.duration.is_some() {
        spec.duration = args.duration;
    }
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let planned = Instant::now();
    let plan = plan_sweep(&spec)?;
    let owned = plan.runs_of(shard).len();
    println!(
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
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("installing the Ctrl-C handler")?;
    }
    let bar = progress_bar(owned);
    let started = Instant::now();
    let outcome = run_scene_sweep(
        &plan,
        &SweepRun {
            out: args.out.clone(),
            shard,
            resume: args.resume,
        },
        || bar.inc(1),
        || interrupted.load(Ordering::SeqCst),
    )?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let ran = owned - outcome.resumed;
    println!(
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
        println!(
            "interrupted: finished runs are in {}; run again with --resume",
            outcome.csv.display()
        );
        return Ok(());
    }
    report_sweep(&outcome.csv, &plan.name, !args.no_plots && shard.is_none())
}

fn bench(args: BenchArgs) -> Result<()> {
    use fulcrum_experiments::bench::{BenchOptions, format_report, run_bench};
    let options = BenchOptions {
        rounds: args.rounds,
        scene: args.scene.clone(),
        scene_seconds: args.scene_seconds,
        ..BenchOptions::default()
    };
    let timings = run_bench(&options, |s| eprintln!("timing: {s}"))?;
    print!(
        "{}",
        format_report(&timings, rayon::current_num_threads(), &args.scene)
    );
    Ok(())
}

fn sweep_merge(args: SweepMergeArgs) -> Result<()> {
    let runs = merge_shards(&args.inputs, &args.output)?;
    println!(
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
fn report_sweep(csv: &std::path::Path, name: &str, plots: bool) -> Result<()> {
    let (params, cells) = summarise_sweep(csv)?;
    let mut quantities: Vec<&str> = Vec::new();
    for c in &cells {
        if !quantities.contains(&c.quantity.as_str()) {
            quantities.push(&c.quantity);
        }
    }
    for q in quantities {
        let unit = if q.ends_with("_m") { "mm" } else { "N" };
        let scale = if q.ends_with("_m") { 1e3 } else { 1.0 };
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
        println!("\n{q} ({unit}, mean ± std over seeds)");
        print!("{:>28}", params.join(" "));
        for l in &labels {
            print!(" {l:>20}");
        }
        println!();
        for v in points {
            print!("{:>28}", v.join(" "));
            for l in &labels {
                match cells
                    .iter()
                    .find(|c| c.quantity == q && &c.estimator == l && &c.values == v)
                {
                    Some(c) => print!(
                        " {:>20}",
                        format!("{:.3} ± {:.3}", c.spread.mean * scale, c.spread.std * scale)
                    ),
                    None => print!(" {:>20}", "-"),
                }
            }
            println!();
        }
    }
    if plots {
        let dir = csv.parent().unwrap_or_else(|| std::path::Path::new("."));
        let files = plot_sweep_cells(dir, name, &params, &cells)?;
        println!("\n{} plots -> {}", files.len(), dir.display());
    }
    println!("-> {}", csv.display());
    Ok(())
}

fn describe_stop(s: &fulcrum_sim::agent::StopReason) -> String {
    match s {
        fulcrum_sim::agent::StopReason::Unsafe { value, threshold } => {
            format!("unsafe contact (vibration {value:.3} above {threshold:.3})")
        }
        other => other.name().to_string(),
    }
}

fn check_scene(args: CheckSceneArgs) -> Result<()> {
    let world = fulcrum_sim::world::World::from_file(&args.scene)?;
    let arm = world.arm();
    println!(
        "{}: ok ({} from {}, {} movable joints, instrument {} m, estimators: {})",
        args.scene.display(),
        arm.chain.robot_name,
        arm.chain.source.display(),
        arm.chain.dof(),
        arm.instrument_length,
        world
            .estimators()
            .tip_labels()
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Experiment(a) => experiment(a),
        Command::Estimate(a) => estimate(a),
        Command::Run(a) => run(a),
        Command::CheckScene(a) => check_scene(a),
        Command::Sweep(a) => sweep(a),
        Command::SweepMerge(a) => sweep_merge(a),
        Command::Bench(a) => bench(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // The whole chain on one line: file, then field, then what is wrong.
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
