//! The results: medians, tidy CSVs, Fig. 3e and 3f.

use super::*;
use crate::ExperimentError;
use crate::output::write_rows;
use crate::plot::{plot_boxes, plot_lines};
use crate::replay::write_toml;
use serde::Serialize;
use std::path::Path;

/// The experiment's results.
#[derive(Debug, Clone, PartialEq)]
pub struct HapticResult {
    /// The design.
    pub params: HapticParams,
    /// The subjects.
    pub subjects: Vec<SubjectDraw>,
    /// One row per trial, in plan order.
    pub trials: Vec<TrialRow>,
    /// Penetration profiles, trial by trial.
    pub profiles: Vec<ProfileRow>,
}

impl HapticResult {
    /// Distances travelled with `tip`, m.
    pub fn distances(&self, tip: &str) -> Vec<f64> {
        self.trials
            .iter()
            .filter(|t| t.tip == tip)
            .map(|t| t.distance_m)
            .collect()
    }

    /// Median distance travelled with `tip`, m.
    pub fn median_distance(&self, tip: &str) -> f64 {
        median(self.distances(tip))
    }

    /// Mean true penetration against distance for `tip`, over every trial that reached each
    /// bin: `(bin centre, mean, trials)`.
    pub fn penetration_curve(&self, tip: &str) -> Vec<(f64, f64, usize)> {
        let mut bins: std::collections::BTreeMap<u64, (f64, f64, usize)> = Default::default();
        for p in self.profiles.iter().filter(|p| p.tip == tip) {
            let key = (p.distance_m / self.params.bin).floor() as u64;
            let e = bins.entry(key).or_insert((p.distance_m, 0.0, 0));
            e.1 += p.penetration_m;
            e.2 += 1;
        }
        bins.into_values()
            .map(|(d, sum, n)| (d, sum / n as f64, n))
            .collect()
    }
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| !x.is_nan());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[derive(Serialize)]
pub(crate) struct SubjectRow {
    subject: usize,
    stiffness: f64,
    damping: f64,
    reaction_delay_s: f64,
    tremor_amplitude_n: f64,
    slide_speed_m_s: f64,
    press_depth_m: f64,
    stop_threshold: f64,
}

pub(crate) fn write_outputs(
    result: &HapticResult,
    dir: &Path,
    plots: bool,
) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(ExperimentError::io(dir))?;
    write_toml(&dir.join("params.toml"), &result.params)?;
    write_rows(&dir.join("haptic_trials.csv"), &result.trials)?;
    write_rows(&dir.join("haptic_penetration.csv"), &result.profiles)?;
    let subjects: Vec<SubjectRow> = result
        .subjects
        .iter()
        .map(|s| SubjectRow {
            subject: s.index,
            stiffness: s.subject.stiffness,
            damping: s.subject.damping,
            reaction_delay_s: s.subject.reaction_delay,
            tremor_amplitude_n: s.subject.tremor_amplitude,
            slide_speed_m_s: s.subject.slide_speed,
            press_depth_m: s.subject.press_depth,
            stop_threshold: s.stop.threshold,
        })
        .collect();
    write_rows(&dir.join("haptic_subjects.csv"), &subjects)?;
    if !plots {
        return Ok(());
    }
    let tips = &result.params.tips;
    let groups: Vec<(&str, Vec<f64>)> = tips
        .iter()
        .map(|t| (t.as_str(), result.distances(t)))
        .collect();
    plot_boxes(
        &dir.join("fig3e.png"),
        "Fig. 3e: distance travelled over the wall before stopping",
        "distance travelled [mm]",
        &groups,
    )?;
    let curves: Vec<(&str, Vec<(f64, f64)>)> = tips
        .iter()
        .map(|t| {
            // Bins reached by fewer than half the trials are one subject's last moments.
            let trials = result.trials.iter().filter(|r| &r.tip == t).count();
            let c = result.penetration_curve(t);
            let points = c
                .into_iter()
                .filter(|&(_, _, n)| 2 * n >= trials)
                .map(|(d, m, _)| (d, m))
                .collect();
            (t.as_str(), points)
        })
        .collect();
    plot_lines(
        &dir.join("fig3f.png"),
        "Fig. 3f: true tip penetration into the wall",
        "distance travelled [mm]",
        "penetration [mm] (negative: above the wall)",
        1e3,
        &curves,
    )
}
