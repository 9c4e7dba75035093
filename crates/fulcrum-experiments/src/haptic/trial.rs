//! One trial through the one driver: the slide and the penetration binned by distance.

use super::*;
use crate::ExperimentError;
use crate::observers::SlideTracker;
use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::agent::StopReason;
use fulcrum_sim::run::{Flow, Observer, Runner};
use fulcrum_sim::scene::CompiledScene;
use fulcrum_sim::world::{StepReport, World};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// What one trial gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Position in the subject's session.
    pub order: usize,
    /// Subject index.
    pub subject: usize,
    /// Repetition index.
    pub repetition: usize,
    /// Tip estimate.
    pub tip: String,
    /// Run seed.
    pub seed: u64,
    /// `fully-inserted`, `unsafe`, or `timeout` (the scene's duration ran out).
    pub stop: String,
    /// Vibration measure when the subject stopped as unsafe (NaN otherwise).
    pub stop_vibration: f64,
    /// Time sliding, s.
    pub slide_time_s: f64,
    /// Distance the true tip travelled over the wall, m (Fig. 3e).
    pub distance_m: f64,
    /// Mean true penetration while sliding, m (positive inside the wall).
    pub penetration_mean_m: f64,
    /// Largest true penetration while sliding, m.
    pub penetration_max_m: f64,
}

/// Mean true penetration over one distance bin of one trial (Fig. 3f).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileRow {
    /// Subject index.
    pub subject: usize,
    /// Repetition index.
    pub repetition: usize,
    /// Tip estimate.
    pub tip: String,
    /// Centre of the distance bin, m.
    pub distance_m: f64,
    /// Mean true penetration over the bin, m (positive inside the wall).
    pub penetration_m: f64,
}

/// Penetration of the true tip while sliding, binned by the distance slid.
pub(crate) struct TrialObserver {
    tracker: SlideTracker,
    bin: f64,
    sum: f64,
    max: f64,
    n: u64,
    slide_steps: u64,
    bins: Vec<(f64, u64)>,
}

impl Observer<ExperimentError> for TrialObserver {
    fn step(&mut self, r: &StepReport, _world: &World) -> Result<Flow, ExperimentError> {
        let (Some(h), Some(w)) = (r.hand, r.wall) else {
            return Ok(Flow::Continue);
        };
        if let Some(d) = self.tracker.update(h.phase, &r.truth.tip_world) {
            self.slide_steps += 1;
            let p = w.true_penetration;
            self.sum += p;
            self.max = self.max.max(p);
            self.n += 1;
            let k = (d / self.bin).floor() as usize;
            if self.bins.len() <= k {
                self.bins.resize(k + 1, (0.0, 0));
            }
            self.bins[k].0 += p;
            self.bins[k].1 += 1;
        }
        Ok(Flow::Continue)
    }
}

pub(crate) fn run_trial(
    scene: &CompiledScene,
    trial: &Trial,
    bin: f64,
    rrd: Option<PathBuf>,
) -> Result<(TrialRow, Vec<ProfileRow>), ExperimentError> {
    let mut world = World::new(scene).map_err(ExperimentError::Scene)?;
    let mut recorder = trial_recorder(scene, trial, &world, rrd)?;
    let normal = world
        .virtual_wall()
        .map(|w| w.normal_world)
        .ok_or_else(|| ExperimentError::param("virtual_wall", "none", "a [virtual_wall]"))?;
    let mut trial_obs = TrialObserver {
        tracker: SlideTracker::new(normal),
        bin,
        sum: 0.0,
        max: f64::NEG_INFINITY,
        n: 0,
        slide_steps: 0,
        bins: Vec::new(),
    };
    let mut observers: Vec<&mut dyn Observer<ExperimentError>> = vec![&mut trial_obs];
    if let Some(rec) = recorder.as_mut() {
        observers.push(rec);
    }
    let outcome =
        Runner::for_duration(&world, scene.duration.get()).run(&mut world, &mut observers)?;
    crate::error::check_diverged(&trial_name(trial), &outcome, scene.dt.get())?;
    let stop = outcome.hand_stop().map(|(r, _)| r);
    Ok(trial_obs.rows(trial, stop, scene.dt.get()))
}

/// The recorder of a trial's run into `rrd`, when given.
fn trial_recorder(
    scene: &CompiledScene,
    trial: &Trial,
    world: &World,
    rrd: Option<PathBuf>,
) -> Result<Option<RrdRecorder>, ExperimentError> {
    let Some(path) = rrd else {
        return Ok(None);
    };
    let text = toml::to_string(scene.scene()).map_err(|e| ExperimentError::Toml {
        path: path.clone(),
        message: e.to_string(),
    })?;
    Ok(Some(RrdRecorder::new(
        &RrdTarget::File(path),
        &trial_name(trial),
        &text,
        world,
        RecordOptions::default(),
    )?))
}

impl TrialObserver {
    /// The trial's row and its penetration profile (`stop`: why the hand let go; `dt`: the
    /// control period, s).
    fn rows(self, trial: &Trial, stop: Option<StopReason>, dt: f64) -> (TrialRow, Vec<ProfileRow>) {
        let TrialObserver {
            tracker,
            bin,
            sum,
            max,
            n,
            slide_steps,
            bins,
        } = self;
        let profile = bins
            .iter()
            .enumerate()
            .filter(|(_, (_, c))| *c > 0)
            .map(|(k, (s, c))| ProfileRow {
                subject: trial.subject,
                repetition: trial.repetition,
                tip: trial.tip.clone(),
                distance_m: (k as f64 + 0.5) * bin,
                penetration_m: s / *c as f64,
            })
            .collect();
        let row = TrialRow {
            order: trial.order,
            subject: trial.subject,
            repetition: trial.repetition,
            tip: trial.tip.clone(),
            seed: trial.seed,
            stop: stop.map_or("timeout", |s| s.name()).to_string(),
            stop_vibration: match stop {
                Some(StopReason::Unsafe { value, .. }) => value,
                _ => f64::NAN,
            },
            slide_time_s: slide_steps as f64 * dt,
            distance_m: tracker.distance().unwrap_or(0.0),
            penetration_mean_m: if n > 0 { sum / n as f64 } else { f64::NAN },
            penetration_max_m: if n > 0 { max } else { f64::NAN },
        };
        (row, profile)
    }
}

/// File name of a trial's recording (without extension).
pub(crate) fn trial_name(t: &Trial) -> String {
    format!(
        "haptic_{}_S{:02}_R{:02}",
        t.tip.replace('+', "-"),
        t.subject,
        t.repetition
    )
}
