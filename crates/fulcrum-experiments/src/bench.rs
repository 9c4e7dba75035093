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
use fulcrum_sim::run::{Flow, Observer, Runner};
use fulcrum_sim::scene::{CompiledScene, Scene};
use fulcrum_sim::world::World;
use nalgebra::Point3;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    let mut out = Vec::new();
    let samples = stream(20_000);
    let n = samples.len();

    stage("EKF step");
    let mut ekf = FulcrumEkf::new(EkfParams::default()).map_err(param)?;
    let mut k = 0;
    let v = per_call(o.rounds, 100_000, || {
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
        let v = per_call(o.rounds, 100_000, || {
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
    let v = per_call(o.rounds, 200_000, || {
        k = (k + 1) % n;
        black_box(refine.update(black_box(&f), black_box(&samples[k])));
    });
    out.push(Timing::of(
        "refinement step",
        "µs",
        v.iter().map(|s| s * 1e6).collect(),
    ));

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
    out.extend(stage_breakdown(&mut world, o.rounds, untimed, &mut stage)?);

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
    out.extend(fixtures(o, &mut stage)?);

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

    stage("Fig. 3a sweep, 20 levels × 20 seeds × 6 s");
    let mut p = SweepParams::paper(SweepKind::Noise);
    p.levels_deg = (0..20).map(|k| k as f64 * 0.25).collect();
    p.seeds = 20;
    let mut secs = Vec::new();
    for _ in 0..o.rounds.min(3) {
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

/// A shaft's (top, bottom) points, world frame, m.
type Segment = (Point3<f64>, Point3<f64>);

/// The true tip's path and the shaft's (top, bottom) below the incision on every step of the
/// scene's run, through the one driver (its end rules: the hand's stop, a divergence, the
/// instrument out).
fn tip_and_shaft_paths(
    world: &mut World,
    duration: f64,
) -> Result<(Vec<Point3<f64>>, Vec<Segment>), ExperimentError> {
    struct Paths {
        length: f64,
        tips: Vec<Point3<f64>>,
        shafts: Vec<Segment>,
    }
    impl Observer<ExperimentError> for Paths {
        fn step(
            &mut self,
            r: &fulcrum_sim::world::StepReport,
            _: &World,
        ) -> Result<Flow, ExperimentError> {
            self.tips.push(r.truth.tip_world);
            self.shafts.push(r.truth.shaft_below_incision(self.length));
            Ok(Flow::Continue)
        }
    }
    let mut paths = Paths {
        length: world.arm().instrument_length,
        tips: Vec::new(),
        shafts: Vec::new(),
    };
    let outcome = Runner::for_duration(world, duration).run(world, &mut [&mut paths])?;
    crate::error::check_diverged("the benchmark scene", &outcome, world.dt())?;
    Ok((paths.tips, paths.shafts))
}

/// The fixtures' cost: one query of the largest mesh of the fixtures' scene (a tip sliding
/// over it, near its surface: the 1 kHz loop's case), and the step of the whole haptic trial
/// with the scene's fixtures against the same trial with the wall alone.
fn fixtures(
    o: &BenchOptions,
    stage: &mut impl FnMut(&str),
) -> Result<Vec<Timing>, ExperimentError> {
    let load = |path: &Path| -> Result<CompiledScene, ExperimentError> {
        Scene::load(path).map_err(|e| ExperimentError::Scene(e.into()))
    };
    let scene = load(&o.fixture_scene)?;
    let mut out = Vec::new();
    if let Some(mesh) = scene
        .fixtures
        .iter()
        .filter_map(|f| f.mesh.as_deref())
        .max_by_key(|m| m.triangle_count())
    {
        let triangles = mesh.triangle_count();
        let name = format!("fixture query, {triangles}-triangle mesh");
        stage(&name);
        let fixture = fulcrum_sim::fixtures::Fixture::from_mesh(mesh, &Default::default())
            .map_err(|e| ExperimentError::param("--fixture-scene", e.to_string(), "a mesh"))?;
        // 1 000 points on a lissajous over the mesh's box, from 1 cm inside to 1 cm outside
        // its surface along the ray from its centre (the tip's path over an organ).
        let (lo, hi) = mesh.bounds();
        let centre = nalgebra::center(&lo, &hi);
        let points: Vec<Point3<f64>> = (0..1000)
            .map(|k| {
                let t = k as f64 * 1e-3 * std::f64::consts::TAU;
                let d =
                    nalgebra::Vector3::new(t.cos(), (2.0 * t).sin(), 0.6 + 0.3 * (3.0 * t).sin());
                let on = fixture
                    .contact(&(centre + d.normalize().component_mul(&(hi - lo)) * 2.0))
                    .map_or(centre, |c| c.surface_world);
                on + (on - centre).normalize() * 0.01 * (5.0 * t).sin()
            })
            .collect();
        let mut k = 0;
        let v = per_call(o.rounds, 200_000, || {
            k = (k + 1) % points.len();
            black_box(fixture.contact(black_box(&points[k])));
        });
        out.push(Timing::of(
            &format!("{name}, ±1 cm, cold"),
            "µs",
            v.iter().map(|s| s * 1e6).collect(),
        ));
        // As the loop queries it: the true tip's path over the trial (the subject's warm-up,
        // then the slide across it), each query near the last one's nearest point.
        let index = scene
            .fixtures
            .iter()
            .position(|f| {
                f.mesh
                    .as_ref()
                    .is_some_and(|m| m.triangle_count() == triangles)
            })
            .unwrap_or_default();
        let mut world = World::new(&scene).map_err(ExperimentError::Scene)?;
        let (path, shafts) = tip_and_shaft_paths(&mut world, scene.duration.get())?;
        let placed = world.fixtures()[index].fixture().clone();
        let (mut k, mut near) = (0, None);
        let v = per_call(o.rounds, path.len().max(200_000), || {
            k = (k + 1) % path.len();
            let c = placed.contact_near(black_box(&path[k]), near.as_ref());
            near = c.map(|c| c.surface_world);
        });
        out.push(
            Timing::of(
                &format!("{name}, the tip's path"),
                "µs",
                v.iter().map(|s| s * 1e6).collect(),
            )
            .at_most(1.0),
        );
        // A shaft guard's query on the same path: the capsule of the shaft below the incision
        // against the mesh (parry's contact, no hint).
        let radius = scene.robot.instrument_radius.get();
        let mut k = 0;
        let v = per_call(o.rounds, shafts.len().max(20_000), || {
            k = (k + 1) % shafts.len();
            let (top, bottom) = &shafts[k];
            black_box(placed.shaft_contact(black_box(top), black_box(bottom), radius));
        });
        out.push(Timing::of(
            &format!("{name}, the shaft's path (a shaft guard)"),
            "µs",
            v.iter().map(|s| s * 1e6).collect(),
        ));
    }
    // Each round runs the whole trial of each scene (to its hand's stop), in turn.
    let wall = load(&o.wall_scene)?;
    stage("physics step, fixtures against the wall alone");
    let trial = |scene: &CompiledScene| -> Result<f64, ExperimentError> {
        let mut world = World::new(scene).map_err(ExperimentError::Scene)?;
        let none: &mut [&mut dyn Observer<ExperimentError>] = &mut [];
        let outcome = Runner::for_duration(&world, scene.duration.get()).run(&mut world, none)?;
        crate::error::check_diverged("the benchmark scene", &outcome, world.dt())?;
        Ok(outcome.wall_clock / outcome.steps.max(1) as f64 * 1e6)
    };
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for _ in 0..o.rounds {
        with.push(trial(&scene)?);
        without.push(trial(&wall)?);
    }
    let ratio: Vec<f64> = with.iter().zip(&without).map(|(a, b)| a / b).collect();
    let label = |s: &Scene, p: &Path| s.name_or(p);
    out.push(Timing::of(
        &format!(
            "physics step, {} ({} fixtures)",
            label(&scene, &o.fixture_scene),
            scene.fixtures.len()
        ),
        "µs",
        with,
    ));
    out.push(Timing::of(
        &format!(
            "physics step, {} (the wall alone)",
            label(&wall, &o.wall_scene)
        ),
        "µs",
        without,
    ));
    out.push(Timing::of("  fixtures' step / the wall's step", "×", ratio).at_most(1.2));
    Ok(out)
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
