//! `fulcrum run`: a scene, headless, with a per-step CSV and a summary.

use crate::ExperimentError;
use crate::stats::ErrorAccumulator;
use crate::sweep::write_rows;
use crate::trace::{RowWriter, xyz};
use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::world::World;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    /// `wrist_tracking_error_m`.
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
    /// The summary rows (second half of the run: after convergence).
    pub rows: Vec<SummaryRow>,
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

/// Runs the scene at `scene_path` for its duration (or `duration` s). `on_step` is called every
/// step (a progress bar, an interrupt check: return `false` to stop early; the CSV and the
/// recording keep every finished step).
pub fn run_scene(
    scene_path: &Path,
    duration: Option<f64>,
    outputs: Option<&RunOutputs>,
    mut on_step: impl FnMut(u64, u64) -> bool,
) -> Result<RunSummary, ExperimentError> {
    let mut scene = fulcrum_sim::scene::Scene::load(scene_path)
        .map_err(|e| ExperimentError::Scene(e.into()))?;
    if let Some(d) = duration {
        if !(d > 0.0 && d.is_finite()) {
            return Err(ExperimentError::param("--duration", d, "> 0 s"));
        }
        scene.duration = d;
    }
    let name = scene.name_or(scene_path);
    let mut world = World::new(&scene, scene_path).map_err(ExperimentError::Scene)?;
    let fulcrum_labels: Vec<String> = world
        .estimators()
        .outputs()
        .iter()
        .map(|o| o.label.clone())
        .collect();
    let tip_labels: Vec<String> = world.estimators().tip_labels().map(str::to_owned).collect();
    let mut writer = match outputs {
        Some(o) => {
            std::fs::create_dir_all(&o.dir).map_err(ExperimentError::io(&o.dir))?;
            if o.csv {
                let mut header: Vec<String> = ["t", "p_x", "p_y", "p_z", "i_x", "i_y", "i_z"]
                    .iter()
                    .map(|s| s.to_string())
                    .collect();
                for c in ["true_p", "true_tip", "true_f", "target", "wall_force"] {
                    header.extend(xyz(c));
                }
                header.push("wall_deflection".into());
                header.extend(["tau_0", "tau_1", "tau_2"].map(String::from));
                fulcrum_labels.iter().for_each(|l| header.extend(xyz(l)));
                tip_labels
                    .iter()
                    .for_each(|l| header.extend(xyz(&format!("tip_{l}"))));
                Some(RowWriter::create(
                    &o.dir.join(format!("{name}.csv")),
                    &header,
                )?)
            } else {
                None
            }
        }
        None => None,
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
    let (mut force_acc, mut defl_acc, mut track_acc) = (
        ErrorAccumulator::default(),
        ErrorAccumulator::default(),
        ErrorAccumulator::default(),
    );
    let started = Instant::now();
    let mut done = 0;
    for k in 0..steps {
        let r = world.step();
        done = k + 1;
        if k >= summarise_from {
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
            force_acc.push(Some(r.body_wall_force_world.norm()));
            defl_acc.push(Some(r.body_wall_deflection));
            track_acc.push(Some((r.target_world - r.truth.wrist_world).norm()));
        }
        if let Some(w) = writer.as_mut() {
            w.number(r.t);
            r.sample.p_world.iter().for_each(|v| w.number(*v));
            r.sample.dir_world.iter().for_each(|v| w.number(*v));
            w.point(Some(&r.truth.wrist_world));
            w.point(Some(&r.truth.tip_world));
            w.point(Some(&r.truth.incision_world));
            w.point(Some(&r.target_world));
            r.body_wall_force_world.iter().for_each(|v| w.number(*v));
            w.number(r.body_wall_deflection);
            r.torques.iter().for_each(|v| w.number(*v));
            for o in world.estimators().outputs() {
                w.point(o.fulcrum_world.as_ref());
            }
            for (_, tip) in world.estimators().tips() {
                w.point(tip.as_ref());
            }
            w.end_row()?;
        }
        if let Some(rec) = recorder.as_mut() {
            rec.record(&r, &mut world)?;
        }
        if !on_step(k + 1, steps) {
            break;
        }
    }
    let wall_clock = started.elapsed().as_secs_f64();
    if let Some(w) = writer.as_mut() {
        w.flush()?;
    }
    if let Some(rec) = recorder {
        rec.finish()?;
    }
    let mut rows = Vec::new();
    for (l, a) in fulcrum_labels.iter().zip(&fulcrum_acc) {
        rows.push(row(a, &name, "fulcrum_error_m", l));
    }
    for (l, a) in tip_labels.iter().zip(&tip_acc) {
        rows.push(row(a, &name, "tip_error_m", l));
    }
    rows.push(row(&force_acc, &name, "body_wall_force_n", "-"));
    rows.push(row(&defl_acc, &name, "body_wall_deflection_m", "-"));
    rows.push(row(&track_acc, &name, "wrist_tracking_error_m", "-"));
    let summary = RunSummary {
        scene: name.clone(),
        steps: done,
        simulated: done as f64 * scene.dt,
        wall_clock,
        invalid_samples: world.estimators().stats().invalid,
        rows,
    };
    if let Some(o) = outputs {
        write_rows(&o.dir.join(format!("{name}-summary.csv")), &summary.rows)?;
    }
    Ok(summary)
}
