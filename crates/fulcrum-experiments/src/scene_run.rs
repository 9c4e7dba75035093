//! `fulcrum run`: a scene, headless, with a per-step CSV and a summary.

use crate::ExperimentError;
use crate::haptic::SlideTracker;
use crate::stats::ErrorAccumulator;
use crate::sweep::write_rows;
use crate::trace::{MEASUREMENT_COLUMNS, RowWriter, xyz};
use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::agent::{HandPhase, LiveStats, StopReason};
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::{StepReport, World};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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

/// One row of a run's summary: a quantity for one estimator (or `-`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// The scene's name.
    pub scene: String,
    /// `fulcrum_error_m`, `tip_error_m`, `body_wall_force_n`, `body_wall_deflection_m`,
    /// `wrist_tracking_error_m`, `wall_penetration_true_m`, `wall_penetration_estimated_m`
    /// (signed: positive inside the wall), `hand_force_n`.
    pub quantity: String,
    /// Estimator or tip label, `-` for the world's own quantities.
    pub estimator: String,
    /// Mean over the summarised steps.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
    /// Largest value.
    pub max: f64,
    /// Steps summarised.
    pub samples: u64,
}

/// How a scene is run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunOptions {
    /// Simulated time, s (default: the scene's `duration`).
    pub duration: Option<f64>,
    /// Pace the loop to the wall clock (one control period per `dt` of real time), for live
    /// hands.
    pub realtime: bool,
}

/// How the hand's task ended.
#[derive(Debug, Clone, PartialEq)]
pub struct HandOutcome {
    /// Why the hand let go (`None`: the run reached its duration first).
    pub stop: Option<StopReason>,
    /// When, s.
    pub stop_time: Option<f64>,
    /// Distance the true tip travelled over the wall while sliding, m (scripted hands).
    pub slide_distance: Option<f64>,
    /// What a live stream delivered and dropped.
    pub live: Option<LiveStats>,
}

/// The steps a run's summary rows cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SummaryWindow {
    /// The second half of the run (after convergence).
    SecondHalf,
    /// The hand's task: its slide, or every step of a replayed or live hand.
    HandTask,
}

/// What a scene run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Scene name.
    pub scene: String,
    /// Steps run.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated: f64,
    /// Wall-clock time of the loop, s.
    pub wall_clock: f64,
    /// Samples lost (dropouts) and skipped by the estimators.
    pub invalid_samples: u64,
    /// What the summary rows cover.
    pub window: SummaryWindow,
    /// The summary rows (second half of the run, after convergence; with a hand, the steps
    /// of its task: sliding, or every step of a replayed or live hand).
    pub rows: Vec<SummaryRow>,
    /// The hand's outcome, for scenes with one.
    pub hand: Option<HandOutcome>,
}

impl RunSummary {
    /// Simulated seconds per wall-clock second.
    pub fn real_time_factor(&self) -> f64 {
        self.simulated / self.wall_clock
    }

    /// The row of `quantity` for `estimator`.
    pub fn row(&self, quantity: &str, estimator: &str) -> Option<&SummaryRow> {
        self.rows
            .iter()
            .find(|r| r.quantity == quantity && r.estimator == estimator)
    }
}

fn row(acc: &ErrorAccumulator, scene: &str, quantity: &str, estimator: &str) -> SummaryRow {
    let s = acc.stats();
    SummaryRow {
        scene: scene.into(),
        quantity: quantity.into(),
        estimator: estimator.into(),
        mean: s.mean,
        rms: s.rms,
        max: s.max,
        samples: s.samples,
    }
}

/// The per-step CSV of a run: measurement, truth, controller, hand, wall, every estimate.
fn step_header(world: &World, fulcrum_labels: &[String], tip_labels: &[String]) -> Vec<String> {
    let mut header: Vec<String> = MEASUREMENT_COLUMNS.iter().map(|s| s.to_string()).collect();
    for c in ["true_p", "true_tip", "true_f", "target", "wall_force"] {
        header.extend(xyz(c));
    }
    header.push("wall_deflection".into());
    header.extend(["tau_0", "tau_1", "tau_2"].map(String::from));
    if world.has_hand() {
        header.extend(xyz("hand_force"));
        header.push("hand_phase".into());
    }
    if world.virtual_wall().is_some() {
        header.extend(["penetration_true", "penetration_estimated"].map(String::from));
        header.extend(xyz("haptic_force"));
    }
    fulcrum_labels.iter().for_each(|l| header.extend(xyz(l)));
    tip_labels
        .iter()
        .for_each(|l| header.extend(xyz(&format!("tip_{l}"))));
    header
}

fn write_step(w: &mut RowWriter, r: &StepReport, world: &World) -> Result<(), ExperimentError> {
    w.number(r.t);
    r.sample.p_world.iter().for_each(|v| w.number(*v));
    r.sample.dir_world.iter().for_each(|v| w.number(*v));
    w.point(Some(&r.truth.wrist_world));
    w.point(Some(&r.truth.tip_world));
    w.point(Some(&r.truth.incision_world));
    w.point(r.target_world.as_ref());
    r.body_wall_force_world.iter().for_each(|v| w.number(*v));
    w.number(r.body_wall_deflection);
    r.torques.iter().for_each(|v| w.number(*v));
    if let Some(h) = &r.hand {
        h.force_world.iter().for_each(|v| w.number(*v));
        w.text(h.phase.name());
    }
    if let Some(wall) = &r.wall {
        w.number(wall.true_penetration);
        w.number(wall.estimated_penetration.unwrap_or(f64::NAN));
        wall.haptic_force_world.iter().for_each(|v| w.number(*v));
    }
    for o in world.estimators().outputs() {
        w.point(o.fulcrum_world.as_ref());
    }
    for (_, tip) in world.estimators().tips() {
        w.point(tip.as_ref());
    }
    w.end_row()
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
    let scene = Scene::load(scene_path).map_err(|e| ExperimentError::Scene(e.into()))?;
    run_scene_value(scene, scene_path, options, outputs, on_step)
}

/// [`run_scene`] on a scene already in memory (e.g. one point of a sweep); `scene_path` is where
/// its relative paths (URDF, recordings) are resolved from, and the text logged in a recording.
pub fn run_scene_value(
    mut scene: Scene,
    scene_path: &Path,
    options: &RunOptions,
    outputs: Option<&RunOutputs>,
    mut on_step: impl FnMut(u64, u64) -> bool,
) -> Result<RunSummary, ExperimentError> {
    if let Some(d) = options.duration {
        if !(d > 0.0 && d.is_finite()) {
            return Err(ExperimentError::param("--duration", d, "> 0 s"));
        }
        scene.duration = d;
    }
    let name = scene.name_or(scene_path);
    let mut world = World::new(&scene, scene_path).map_err(ExperimentError::Scene)?;
    let fulcrum_labels: Vec<String> = world
        .estimators()
        .fulcrum_labels()
        .map(str::to_owned)
        .collect();
    let tip_labels: Vec<String> = world.estimators().tip_labels().map(str::to_owned).collect();
    let (mut writer, mut hand_writer) = match outputs {
        Some(o) => {
            std::fs::create_dir_all(&o.dir).map_err(ExperimentError::io(&o.dir))?;
            let steps = if o.csv {
                let header = step_header(&world, &fulcrum_labels, &tip_labels);
                Some(RowWriter::create(
                    &o.dir.join(format!("{name}.csv")),
                    &header,
                )?)
            } else {
                None
            };
            let hand = if world.has_hand() {
                Some(RowWriter::create(
                    &o.dir.join(format!("{name}-hand.csv")),
                    &["t", "force_x", "force_y", "force_z", "phase"],
                )?)
            } else {
                None
            };
            (steps, hand)
        }
        None => (None, None),
    };
    let mut recorder = match outputs.and_then(|o| o.rrd.as_ref().map(|t| (o, t))) {
        Some((o, target)) => {
            let text =
                std::fs::read_to_string(scene_path).map_err(ExperimentError::io(scene_path))?;
            Some(RrdRecorder::new(
                target, &name, &text, &mut world, o.record,
            )?)
        }
        None => None,
    };
    let steps = (scene.duration / scene.dt).round() as u64;
    let summarise_from = steps / 2;
    let mut fulcrum_acc = vec![ErrorAccumulator::default(); fulcrum_labels.len()];
    let mut tip_acc = vec![ErrorAccumulator::default(); tip_labels.len()];
    let mut world_acc = vec![ErrorAccumulator::default(); 6];
    let mut slide = world
        .virtual_wall()
        .map(|w| SlideTracker::new(w.normal_world));
    let mut outcome = world.has_hand().then_some(HandOutcome {
        stop: None,
        stop_time: None,
        slide_distance: None,
        live: None,
    });
    let started = Instant::now();
    let mut done = 0;
    for k in 0..steps {
        let r = world.step();
        done = k + 1;
        let summarise = match &r.hand {
            Some(h) => matches!(h.phase, HandPhase::Slide | HandPhase::External),
            None => k >= summarise_from,
        };
        if summarise {
            for (a, o) in fulcrum_acc.iter_mut().zip(world.estimators().outputs()) {
                if let Some(f) = o.fulcrum_world {
                    a.push(Some((f - r.truth.incision_world).norm()));
                }
            }
            for (a, (_, tip)) in tip_acc.iter_mut().zip(world.estimators().tips()) {
                if let Some(t) = tip {
                    a.push(Some((t - r.truth.tip_world).norm()));
                }
            }
            world_acc[0].push(Some(r.body_wall_force_world.norm()));
            world_acc[1].push(Some(r.body_wall_deflection));
            world_acc[2].push(r.target_world.map(|t| (t - r.truth.wrist_world).norm()));
            world_acc[3].push(r.wall.map(|w| w.true_penetration));
            world_acc[4].push(r.wall.and_then(|w| w.estimated_penetration));
            world_acc[5].push(r.hand.map(|h| h.force_world.norm()));
        }
        if let (Some(t), Some(h)) = (slide.as_mut(), &r.hand) {
            t.update(h.phase, &r.truth.tip_world);
        }
        if let Some(w) = writer.as_mut() {
            write_step(w, &r, &world)?;
        }
        if let (Some(w), Some(h)) = (hand_writer.as_mut(), &r.hand)
            && h.stop.is_none()
        {
            // The time the force starts to act: exactly the world's `step · dt`.
            w.number((r.step - 1) as f64 * scene.dt);
            h.force_world.iter().for_each(|v| w.number(*v));
            w.text(h.phase.name());
            w.end_row()?;
        }
        if let Some(rec) = recorder.as_mut() {
            rec.record(&r, &mut world)?;
        }
        if options.realtime {
            let due = Duration::from_secs_f64((k + 1) as f64 * scene.dt);
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let stop = r.hand.and_then(|h| h.stop);
        if let (Some(o), Some(s)) = (outcome.as_mut(), stop) {
            o.stop = Some(s);
            o.stop_time = Some(r.t);
        }
        if !on_step(k + 1, steps) || stop.is_some() {
            break;
        }
    }
    let wall_clock = started.elapsed().as_secs_f64();
    for w in [writer.as_mut(), hand_writer.as_mut()]
        .into_iter()
        .flatten()
    {
        w.flush()?;
    }
    if let Some(rec) = recorder {
        rec.finish()?;
    }
    if let Some(o) = outcome.as_mut() {
        o.slide_distance = slide.as_ref().and_then(SlideTracker::distance);
        o.live = world.live_stats();
    }
    let mut rows = Vec::new();
    for (l, a) in fulcrum_labels.iter().zip(&fulcrum_acc) {
        rows.push(row(a, &name, "fulcrum_error_m", l));
    }
    for (l, a) in tip_labels.iter().zip(&tip_acc) {
        rows.push(row(a, &name, "tip_error_m", l));
    }
    let quantities = [
        "body_wall_force_n",
        "body_wall_deflection_m",
        "wrist_tracking_error_m",
        "wall_penetration_true_m",
        "wall_penetration_estimated_m",
        "hand_force_n",
    ];
    for (q, a) in quantities.iter().zip(&world_acc) {
        if a.stats().samples > 0 {
            rows.push(row(a, &name, q, "-"));
        }
    }
    let summary = RunSummary {
        scene: name.clone(),
        steps: done,
        simulated: done as f64 * scene.dt,
        wall_clock,
        invalid_samples: world.estimators().stats().invalid,
        window: if world.has_hand() {
            SummaryWindow::HandTask
        } else {
            SummaryWindow::SecondHalf
        },
        rows,
        hand: outcome,
    };
    if let Some(o) = outputs {
        write_rows(&o.dir.join(format!("{name}-summary.csv")), &summary.rows)?;
    }
    Ok(summary)
}
