//! `fulcrum bench`: the performance report. Each figure is the median and the spread (min–max)
//! of repeated rounds, timed in the build that runs it (use `--release`); the criterion benches
//! (`cargo bench -p fulcrum-estimation -p fulcrum-sim`) time the same hot paths.

use crate::ExperimentError;
use crate::scene_run::{RunOptions, RunOutputs, run_scene_value};
use crate::sweep::{SweepKind, SweepParams, run_sweep};
use fulcrum_estimation::{
    DongLeastSquares, DongParams, EkfParams, FulcrumEkf, FulcrumEstimator, FulcrumRefinement,
    Measurement,
};
use fulcrum_record::{RecordOptions, RrdTarget};
use fulcrum_sim::WristCircle;
use fulcrum_sim::run::{Observer, Runner};
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use nalgebra::Point3;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod fixtures;
use fixtures::fixtures;

/// The most rounds a report runs (each round of each line takes up to seconds).
pub const MAX_ROUNDS: usize = 1000;

/// One line of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// What was timed.
    pub name: String,
    /// Unit of the figures.
    pub unit: &'static str,
    /// Median over the rounds.
    pub median: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// The target, as text, and whether the median meets it.
    pub target: Option<(String, bool)>,
}

impl Timing {
    fn of(name: &str, unit: &'static str, mut v: Vec<f64>) -> Self {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Self {
            name: name.into(),
            unit,
            median,
            min: v[0],
            max: v[n - 1],
            target: None,
        }
    }

    fn at_most(mut self, limit: f64) -> Self {
        self.target = Some((format!("≤ {limit}"), self.median <= limit));
        self
    }

    fn at_least(mut self, limit: f64) -> Self {
        self.target = Some((format!("≥ {limit}"), self.median >= limit));
        self
    }
}

/// What the report runs.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Rounds of each measurement (default: 5).
    pub rounds: usize,
    /// The default scene (default: `scenes/circle.toml`).
    pub scene: PathBuf,
    /// Simulated seconds of the real-time-factor runs (default: 10).
    pub scene_seconds: f64,
    /// Folder for the recording runs' files (deleted afterwards).
    pub scratch: PathBuf,
    /// The fixtures' scene, timed against `wall_scene` and holding the mesh whose query is
    /// timed (default: `scenes/haptic-organs.toml`).
    pub fixture_scene: PathBuf,
    /// The same task with the wall alone (default: `scenes/haptic-rigid.toml`).
    pub wall_scene: PathBuf,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            rounds: 5,
            scene: PathBuf::from("scenes/circle.toml"),
            scene_seconds: 10.0,
            scratch: std::env::temp_dir().join(format!("fulcrum-bench-{}", std::process::id())),
            fixture_scene: PathBuf::from("scenes/haptic-organs.toml"),
            wall_scene: PathBuf::from("scenes/haptic-rigid.toml"),
        }
    }
}

/// The paper's circle at 1 kHz, pre-computed so that the estimators are timed, not the circle.
fn stream(n: usize) -> Vec<Measurement> {
    let circle = WristCircle::default();
    (0..n)
        .filter_map(|k| {
            let t = k as f64 * 1e-3;
            let p = circle.position_world(t);
            Measurement::new(t, p, Point3::origin() - p).ok()
        })
        .collect()
}

fn per_call(rounds: usize, calls: usize, mut f: impl FnMut()) -> Vec<f64> {
    (0..rounds)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..calls {
                f();
            }
            t.elapsed().as_secs_f64() / calls as f64
        })
        .collect()
}

fn param(e: fulcrum_estimation::ParamError) -> ExperimentError {
    ExperimentError::param(e.field(), e.value_text(), e.requirement())
}

/// Runs the report, calling `stage` with the name of each measurement as it starts.
pub fn run_bench(
    o: &BenchOptions,
    mut stage: impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    // Checked before anything runs: a bad value must not wait for the timings before it.
    if !(1..=MAX_ROUNDS).contains(&o.rounds) {
        return Err(ExperimentError::param(
            "--rounds",
            o.rounds,
            "a whole number in [1, 1000]",
        ));
    }
    if fulcrum_sim::range::SimDuration::new(o.scene_seconds).is_err() {
        return Err(ExperimentError::param(
            "--scene-seconds",
            o.scene_seconds,
            "in (0, 1e7] s",
        ));
    }
    let mut out = estimator_timings(o.rounds, &mut stage)?;
    out.extend(scene_timings(o, &mut stage)?);
    out.extend(sweep_timings(o.rounds, &mut stage)?);
    Ok(out)
}

/// The estimators' steps (EKF, Dong at three buffer lengths, the refinement) on the paper's
/// circle.
fn estimator_timings(
    rounds: usize,
    stage: &mut impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    let mut out = Vec::new();
    let samples = stream(20_000);
    let n = samples.len();

    stage("EKF step");
    let mut ekf = FulcrumEkf::new(EkfParams::default()).map_err(param)?;
    let mut k = 0;
    let v = per_call(rounds, 100_000, || {
        if k == n {
            k = 0;
            ekf.reset();
        }
        black_box(ekf.update(black_box(&samples[k])));
        k += 1;
    });
    out.push(Timing::of("EKF step", "µs", v.iter().map(|s| s * 1e6).collect()).at_most(0.3));

    for buffer_len in [10usize, 100, 1000] {
        stage(&format!("Dong update, n = {buffer_len}"));
        let mut dong = DongLeastSquares::new(DongParams {
            buffer_len,
            ..DongParams::default()
        })
        .map_err(param)?;
        for m in &samples {
            dong.update(m);
        }
        // The steady state a controller pays (add + evict), time kept increasing by shifting
        // the stream on each pass (as the criterion bench does).
        let mut k = 0;
        let mut t0 = samples.last().map_or(0.0, |m| m.t());
        let v = per_call(rounds, 100_000, || {
            if k == n {
                k = 0;
                t0 += n as f64 * 1e-3;
            }
            let s = &samples[k];
            if let Ok(m) = Measurement::new(t0 + s.t(), *s.p_world(), s.dir_world().into_inner()) {
                black_box(dong.update(black_box(&m)));
            }
            k += 1;
        });
        out.push(
            Timing::of(
                &format!("Dong update, n = {buffer_len}"),
                "µs",
                v.iter().map(|s| s * 1e6).collect(),
            )
            .at_most(0.1),
        );
    }

    stage("refinement step");
    let mut refine = FulcrumRefinement::new(0.01).map_err(param)?;
    let f = Point3::new(0.001, 0.0, 0.0);
    let mut k = 0;
    let v = per_call(rounds, 200_000, || {
        k = (k + 1) % n;
        black_box(refine.update(black_box(&f), black_box(&samples[k])));
    });
    out.push(Timing::of(
        "refinement step",
        "µs",
        v.iter().map(|s| s * 1e6).collect(),
    ));

    Ok(out)
}

/// The default scene's physics step, its stages, the fixtures and the real-time factors.
fn scene_timings(
    o: &BenchOptions,
    stage: &mut impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    let mut out = Vec::new();
    stage("physics step of the default scene");
    let scene = Scene::load(&o.scene).map_err(|e| ExperimentError::Scene(e.into()))?;
    let mut world = World::new(&scene).map_err(ExperimentError::Scene)?;
    // Through the one driver, without observers: 2 s to converge, then rounds of 20 000 steps
    // (long enough that the median over rounds is stable to about 1 %).
    let steps = |world: &mut World, n: u64| -> Result<f64, ExperimentError> {
        let none: &mut [&mut dyn Observer<ExperimentError>] = &mut [];
        let outcome = Runner::for_steps(n).run(world, none)?;
        crate::error::check_diverged("the benchmark scene", &outcome, world.dt())?;
        ran_to_the_end(&outcome)?;
        Ok(outcome.wall_clock / outcome.steps as f64)
    };
    steps(&mut world, 2000)?;
    let v = (0..o.rounds)
        .map(|_| steps(&mut world, 20_000))
        .collect::<Result<Vec<f64>, _>>()?;
    let physics = Timing::of(
        &format!(
            "physics step, {} with {} tips",
            scene.name_or(&o.scene),
            world.estimators().tip_labels().count()
        ),
        "µs",
        v.iter().map(|s| s * 1e6).collect(),
    )
    .at_most(8.0);
    let untimed = physics.median;
    out.push(physics);
    out.extend(stage_breakdown(&mut world, o.rounds, untimed, &mut *stage)?);

    let rtf = |outputs: Option<&RunOutputs>| -> Result<Vec<f64>, ExperimentError> {
        (0..o.rounds)
            .map(|_| {
                let s = run_scene_value(
                    scene.clone(),
                    &RunOptions {
                        duration: Some(o.scene_seconds),
                        realtime: None,
                    },
                    outputs,
                    |_, _| true,
                )?;
                Ok(s.real_time_factor())
            })
            .collect()
    };
    out.extend(fixtures(o, &mut *stage)?);

    stage("real-time factor, headless");
    out.push(Timing::of("real-time factor, headless", "×", rtf(None)?).at_least(125.0));
    stage("real-time factor, recording");
    let rec = RunOutputs {
        dir: o.scratch.clone(),
        csv: true,
        rrd: Some(RrdTarget::File(o.scratch.join("bench.rrd"))),
        record: RecordOptions::default(),
    };
    let recorded = rtf(Some(&rec));
    let _ = std::fs::remove_dir_all(&o.scratch);
    out.push(
        Timing::of(
            "real-time factor, recording .rrd + CSV at full rate",
            "×",
            recorded?,
        )
        .at_least(20.0),
    );

    Ok(out)
}

/// The Fig. 3a sweep's wall-clock time and its throughput.
fn sweep_timings(
    rounds: usize,
    stage: &mut impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    let mut out = Vec::new();
    stage("Fig. 3a sweep, 20 levels × 20 seeds × 6 s");
    let mut p = SweepParams::paper(SweepKind::Noise);
    p.levels_deg = (0..20).map(|k| k as f64 * 0.25).collect();
    p.seeds = 20;
    let mut secs = Vec::new();
    for _ in 0..rounds.min(3) {
        let t = Instant::now();
        run_sweep(&p, None, &|| ())?;
        secs.push(t.elapsed().as_secs_f64());
    }
    let runs = (p.levels_deg.len() * p.seeds) as f64;
    out.push(Timing::of("Fig. 3a sweep, 400 runs", "s", secs.clone()).at_most(10.0));
    out.push(Timing::of(
        "sweep throughput",
        "runs/s",
        secs.iter().map(|s| runs / s).collect(),
    ));
    Ok(out)
}

/// A timed round must run every step it planned: a scene whose hand ends its trial (or whose
/// instrument leaves the body) would time a fraction of the steps and divide by all of them.
fn ran_to_the_end(outcome: &fulcrum_sim::run::RunOutcome) -> Result<(), ExperimentError> {
    if outcome.steps < outcome.planned_steps {
        return Err(ExperimentError::param(
            "--scene",
            format!(
                "a scene whose run stops after {} of {} steps ({})",
                outcome.steps,
                outcome.planned_steps,
                outcome.stop.early_end().unwrap_or_default()
            ),
            "a scene that runs on (a hand that ends its trial stops the run: time a scene without one)",
        ));
    }
    Ok(())
}

/// The step's time stage by stage ([`fulcrum_sim::stages`]): rounds of 20 000 steps with the
/// per-stage timers on, each stage's mean per step; then the timers' own cost (the timed step
/// against `untimed_us`, the median step with them off) and what lies outside the stages (the
/// runner's loop and its stop checks).
fn stage_breakdown(
    world: &mut World,
    rounds: usize,
    untimed_us: f64,
    stage: &mut impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    use fulcrum_sim::stages::Stage;
    stage("the step, stage by stage");
    let none: &mut [&mut dyn Observer<ExperimentError>] = &mut [];
    let n = 20_000u64;
    let mut per_stage = vec![Vec::new(); Stage::ALL.len()];
    let (mut timed, mut outside) = (Vec::new(), Vec::new());
    world.time_stages(true);
    for _ in 0..rounds {
        world.reset_stage_times();
        let outcome = Runner::for_steps(n).run(world, none)?;
        crate::error::check_diverged("the benchmark scene", &outcome, world.dt())?;
        ran_to_the_end(&outcome)?;
        let times = world.stage_times();
        for (k, &s) in Stage::ALL.iter().enumerate() {
            per_stage[k].push(times.per_step(s) * 1e6);
        }
        let step = outcome.wall_clock / outcome.steps as f64;
        timed.push(step * 1e6);
        outside.push((step - times.sum_per_step()) * 1e6);
    }
    world.time_stages(false);
    let mut out: Vec<Timing> = Stage::ALL
        .iter()
        .zip(per_stage)
        .map(|(s, v)| Timing::of(&format!("  stage: {}", s.name()), "µs", v))
        .collect();
    out.push(Timing::of(
        "  outside the stages (the runner's loop)",
        "µs",
        outside,
    ));
    out.push(Timing::of(
        "  the stage timers' own cost (timed − untimed step)",
        "µs",
        timed.iter().map(|t| t - untimed_us).collect(),
    ));
    Ok(out)
}

/// The report as a table.
pub fn format_report(timings: &[Timing], threads: usize, scene: &Path) -> String {
    let mut s = format!(
        "fulcrum bench ({} build, {threads} threads, scene {}): median [min – max]\n",
        if cfg!(debug_assertions) {
            "DEBUG — use --release"
        } else {
            "release"
        },
        scene.display()
    );
    for t in timings {
        let target = match &t.target {
            Some((text, met)) => format!("target {text} {}", if *met { "met" } else { "NOT met" }),
            None => String::new(),
        };
        s.push_str(&format!(
            "{:<52} {:>10.3} {:<6} [{:.3} – {:.3}]  {target}\n",
            t.name, t.median, t.unit, t.min, t.max
        ));
    }
    s
}
