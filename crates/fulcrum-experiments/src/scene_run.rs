//! `fulcrum run`: a scene, headless, with a per-step CSV and a summary.

use crate::ExperimentError;
use crate::expect::ExpectObserver;
use crate::observers::{CouplingCsv, HandCsv, StepCsv, SummaryObserver};
pub use crate::summary::{HandOutcome, RunSummary, SummaryRow, SummaryWindow, Unchecked};
pub use crate::writers::prepare_out_dir;
use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::run::{Observer, OnStep, Runner};
use fulcrum_sim::scene::{CompiledScene, SimDuration};
use fulcrum_sim::world::World;
use std::path::{Path, PathBuf};

/// Where a scene run writes.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutputs {
    /// The folder (created with its parents).
    pub dir: PathBuf,
    /// Write the per-step CSV.
    pub csv: bool,
    /// Record to rerun (a `.rrd` file, or a live viewer).
    pub rrd: Option<RrdTarget>,
    /// What the recording holds and how often.
    pub record: RecordOptions,
}

/// How a scene is run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunOptions {
    /// Simulated time, s (default: the scene's `duration`).
    pub duration: Option<f64>,
    /// Pace the loop to the wall clock (one control period per `dt` of real time), for live
    /// hands, with the scheduling the system granted the loop's thread
    /// (`fulcrum_sim::pacer::request_realtime`, asked before the run; `None`: not paced).
    pub realtime: Option<fulcrum_sim::pacer::Scheduling>,
}

/// Runs the scene at `scene_path` for its duration (or `options.duration`), or until its hand
/// lets go. `on_step` is called every step (a progress bar, an interrupt check: return `false`
/// to stop early; the CSVs and the recording keep every finished step).
///
/// Writes, with `outputs`: `<name>.csv` (every step), `<name>-hand.csv` (the hand's force per
/// step, a recording [`fulcrum_sim::agent::ReplayHand`] replays exactly), `<name>-summary.csv`,
/// and the rerun recording.
pub fn run_scene(
    scene_path: &Path,
    options: &RunOptions,
    outputs: Option<&RunOutputs>,
    on_step: impl FnMut(u64, u64) -> bool,
) -> Result<RunSummary, ExperimentError> {
    let (scene, text) =
        CompiledScene::read(scene_path).map_err(|e| ExperimentError::Scene(e.into()))?;
    run_scene_read(scene, &text, options, outputs, on_step)
}

/// [`run_scene`] on a scene read with [`CompiledScene::read`] (`text` is the file's, logged in
/// the recording): the file is not read again, nor the scene checked again.
pub fn run_scene_read(
    scene: CompiledScene,
    text: &str,
    options: &RunOptions,
    outputs: Option<&RunOutputs>,
    on_step: impl FnMut(u64, u64) -> bool,
) -> Result<RunSummary, ExperimentError> {
    prepare(scene, Some(text), options, outputs)?.run(on_step)
}

/// [`run_scene`] on a scene already in memory (e.g. one point of a sweep); its path is where
/// its relative paths (URDF, recordings) are resolved from, and the text logged in a recording.
pub fn run_scene_value(
    scene: CompiledScene,
    options: &RunOptions,
    outputs: Option<&RunOutputs>,
    on_step: impl FnMut(u64, u64) -> bool,
) -> Result<RunSummary, ExperimentError> {
    prepare(scene, None, options, outputs)?.run(on_step)
}

/// A scene run made ready: its world built (a live hand's socket bound), its files open, not a
/// step run. [`prepare_scene_read`] makes one; [`PreparedRun::run`] runs it. Between the two, a
/// caller can say what the world is (e.g. the port a live hand listens on).
pub struct PreparedRun {
    scene: CompiledScene,
    name: String,
    world: World,
    csv: Option<StepCsv>,
    hand_csv: Option<HandCsv>,
    coupling_csv: Option<CouplingCsv>,
    recorder: Option<RrdRecorder>,
    summary_path: Option<PathBuf>,
    duration_changed: bool,
    realtime: Option<fulcrum_sim::pacer::Scheduling>,
}

/// [`run_scene_read`] up to its first step: the scene checked, the world built, the outputs
/// opened.
pub fn prepare_scene_read(
    scene: CompiledScene,
    text: &str,
    options: &RunOptions,
    outputs: Option<&RunOutputs>,
) -> Result<PreparedRun, ExperimentError> {
    prepare(scene, Some(text), options, outputs)
}

fn prepare(
    mut scene: CompiledScene,
    text: Option<&str>,
    options: &RunOptions,
    outputs: Option<&RunOutputs>,
) -> Result<PreparedRun, ExperimentError> {
    let scene_path = &scene.path().to_owned();
    let written_duration = scene.duration.get();
    if let Some(d) = options.duration {
        let d = SimDuration::new(d)
            .map_err(|e| ExperimentError::param("--duration", e.value, e.requirement))?;
        scene = scene
            .with_duration(d)
            .map_err(|e| ExperimentError::Scene(e.into()))?;
    }
    // Expectations hold for the scene as written (its duration, hence its windows).
    let duration_changed = options.duration.is_some_and(|d| d != written_duration);
    if !duration_changed {
        scene
            .validate_expectations()
            .map_err(|e| ExperimentError::Scene(e.into()))?;
    }
    let name = scene.name_or(scene_path);
    let world = World::new(&scene).map_err(ExperimentError::Scene)?;
    let mut csv = None;
    let mut hand_csv = None;
    let mut coupling_csv = None;
    if let Some(o) = outputs {
        prepare_out_dir(&o.dir)?;
        if o.csv {
            csv = Some(StepCsv::create(&o.dir.join(format!("{name}.csv")), &world)?);
        }
        if world.has_hand() {
            hand_csv = Some(HandCsv::create(&o.dir.join(format!("{name}-hand.csv")))?);
        }
        if o.csv && world.coupling_step().is_some() {
            let path = o.dir.join(format!("{name}-coupling.csv"));
            coupling_csv = Some(CouplingCsv::create(&path)?);
        }
    }
    let recorder = match outputs.and_then(|o| o.rrd.as_ref().map(|t| (o, t))) {
        Some((o, target)) => {
            let text = match text {
                Some(t) => std::borrow::Cow::Borrowed(t),
                None => std::borrow::Cow::Owned(ExperimentError::read_text(scene_path)?),
            };
            Some(RrdRecorder::new(target, &name, &text, &world, o.record)?)
        }
        None => None,
    };
    Ok(PreparedRun {
        summary_path: outputs.map(|o| o.dir.join(format!("{name}-summary.csv"))),
        scene,
        name,
        world,
        csv,
        hand_csv,
        coupling_csv,
        recorder,
        duration_changed,
        realtime: options.realtime,
    })
}

impl PreparedRun {
    /// The world about to run.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Runs it: see [`run_scene`].
    pub fn run(
        mut self,
        on_step: impl FnMut(u64, u64) -> bool,
    ) -> Result<RunSummary, ExperimentError> {
        let (scene, name, world) = (&self.scene, &self.name, &mut self.world);
        let mut runner = Runner::for_duration(world, scene.duration.get());
        if let Some(s) = self.realtime {
            runner = runner.paced(s);
        }
        let mut summary = SummaryObserver::new(world, runner.steps() / 2);
        let mut expect = ExpectObserver::new(&scene.expect, world, runner.steps() / 2);
        let mut progress = OnStep::new(on_step);
        let mut observers: Vec<&mut dyn Observer<ExperimentError>> = vec![&mut summary];
        if !scene.expect.is_empty() && !self.duration_changed {
            observers.push(&mut expect);
        }
        if let Some(o) = self.csv.as_mut() {
            observers.push(o);
        }
        if let Some(o) = self.hand_csv.as_mut() {
            observers.push(o);
        }
        if let Some(o) = self.coupling_csv.as_mut() {
            observers.push(o);
        }
        if let Some(o) = self.recorder.as_mut() {
            observers.push(o);
        }
        observers.push(&mut progress);
        let outcome = runner.run(world, &mut observers)?;
        crate::error::check_diverged(name, &outcome, scene.dt.get())?;
        let mut summary = summary.summary(name, &outcome, world);
        if !scene.expect.is_empty() {
            if self.duration_changed {
                summary.unchecked = Some(Unchecked::DurationChanged);
            } else if summary.cut_short {
                summary.unchecked = Some(Unchecked::CutShort);
            } else {
                summary.checks = expect.checks(&summary);
            }
        }
        if let Some(path) = &self.summary_path {
            // A run stopped before its summary window has no rows: the file still has its header.
            crate::writers::write_table(path, SummaryRow::HEADER, &summary.rows)?;
        }
        Ok(summary)
    }
}
