//! Fig. 3a/3b: fulcrum error against orientation noise (Gaussian) or quantization.

use crate::ExperimentError;
use crate::kinematic::{KinematicSetup, Window, run_kinematic};
use crate::output::OutputOptions;
use crate::plot::{SweepCurve, plot_sweep};
use crate::replay::{EstimateConfigFile, write_toml};
use crate::stats::Spread;
use crate::stats::run_seed;
use crate::trace::TraceWriter;
use fulcrum_sim::estimators::{DongConfig, EkfConfig, OrtmaierConfig};
use fulcrum_sim::{DirectionSensor, EstimatorsConfig, IncisionMotion, WristCircle};
use nalgebra::Point3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// What the sweep varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SweepKind {
    /// Isotropic Gaussian orientation noise, level = σ in degrees (Fig. 3a).
    Noise,
    /// Quantization of the wrist gimbal angles, level = step in degrees (Fig. 3b).
    Quantization,
}

impl SweepKind {
    /// Experiment name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Noise => "noise",
            Self::Quantization => "quantization",
        }
    }
}

/// Parameters of a sweep; the defaults are Sec. V-A/V-B.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParams {
    /// What is swept.
    pub kind: SweepKind,
    /// Levels, degrees (σ for noise, step for quantization).
    pub levels_deg: Vec<f64>,
    /// Runs per level, each with its own seed.
    pub seeds: usize,
    /// Base seed; run seeds derive from it and the run's indices.
    pub base_seed: u64,
    /// Simulated time per run, s.
    pub duration: f64,
    /// Step, s (the scene's type: in [1e-6, 0.1] s).
    pub dt: fulcrum_sim::range::TimeStep,
    /// Errors are summarised from here to the end, s (every buffer is full by then).
    pub window_start: f64,
    /// Wrist circle.
    pub wrist: WristCircle,
    /// True fulcrum, world frame, m.
    pub fulcrum: [f64; 3],
    /// Set the EKF's σα to the injected noise (σ, or step/√12 for quantization), floored at
    /// `ekf_noise_floor_deg`; otherwise keep the configured σα.
    pub ekf_matched_noise: bool,
    /// Smallest σα given to the EKF when matched, degrees.
    pub ekf_noise_floor_deg: f64,
    /// Start each run at a random phase of the circle (drawn from its seed).
    pub random_phase: bool,
    /// Estimators (the EKF's σα is overridden per level when matched).
    pub estimators: EstimatorsConfig,
}

/// Smallest σα the experiments give an EKF matched to the injected noise, degrees: a filter told
/// the measurements are exact never moves its estimate again.
pub const EKF_SIGMA_FLOOR_DEG: f64 = 0.05;

/// The estimators of Fig. 3a/3b: the EKF, Dong with n = 10, 20, 100 and Ortmaier, unrefined.
pub fn paper_fulcrum_estimators() -> EstimatorsConfig {
    EstimatorsConfig {
        ekf: Some(EkfConfig {
            refine: false,
            ..EkfConfig::default()
        }),
        dong: [10, 20, 100]
            .into_iter()
            .map(|n| DongConfig {
                refine: false,
                ..DongConfig::with_buffer(n)
            })
            .collect(),
        ortmaier: vec![OrtmaierConfig::default()],
        ..EstimatorsConfig::default()
    }
}

impl SweepParams {
    /// The paper's setup for `kind`, with 11 levels and 5 seeds per level.
    pub fn paper(kind: SweepKind) -> Self {
        let levels_deg = match kind {
            SweepKind::Noise => (0..=10).map(|k| k as f64 * 0.5).collect(),
            SweepKind::Quantization => (0..=10).map(|k| k as f64 * 0.2).collect(),
        };
        Self {
            kind,
            levels_deg,
            seeds: 5,
            base_seed: 2018,
            duration: 6.0,
            dt: fulcrum_sim::range::TimeStep::of(1e-3),
            window_start: 4.0,
            wrist: WristCircle::default(),
            fulcrum: [0.0; 3],
            ekf_matched_noise: true,
            ekf_noise_floor_deg: EKF_SIGMA_FLOOR_DEG,
            random_phase: true,
            estimators: paper_fulcrum_estimators(),
        }
    }

    /// Checks the parameters before anything runs.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        if self.levels_deg.is_empty() {
            return Err(ExperimentError::param(
                "--levels-deg",
                "[]",
                "at least one level",
            ));
        }
        if let Some(l) = self
            .levels_deg
            .iter()
            .find(|l| !(**l >= 0.0 && l.is_finite()))
        {
            return Err(ExperimentError::param(
                "--levels-deg",
                l,
                "finite and ≥ 0 degrees",
            ));
        }
        if self.seeds == 0 {
            return Err(ExperimentError::param("--seeds", 0, "≥ 1"));
        }
        if !(self.window_start >= 0.0 && self.window_start < self.duration) {
            return Err(ExperimentError::param(
                "window-start",
                self.window_start,
                "≥ 0 and before the end of the run",
            ));
        }
        if !(self.ekf_noise_floor_deg > 0.0) {
            return Err(ExperimentError::param(
                "--ekf-noise-floor-deg",
                self.ekf_noise_floor_deg,
                "> 0",
            ));
        }
        self.wrist.validate()?;
        // Build once so that estimator errors surface before the sweep starts.
        self.estimators_for(self.levels_deg[0]).build()?;
        Ok(())
    }

    /// The sensor at `level_deg`.
    pub fn sensor_for(&self, level_deg: f64) -> DirectionSensor {
        match self.kind {
            SweepKind::Noise => DirectionSensor {
                noise_std: level_deg.to_radians(),
                ..DirectionSensor::default()
            },
            SweepKind::Quantization => DirectionSensor {
                quantization_step: level_deg.to_radians(),
                ..DirectionSensor::default()
            },
        }
    }

    /// The EKF's σα at `level_deg`, degrees.
    pub fn ekf_sigma_deg(&self, level_deg: f64) -> Option<f64> {
        let ekf = self.estimators.ekf.as_ref()?;
        if !self.ekf_matched_noise {
            return Some(ekf.angle_measurement_std_deg);
        }
        let injected = match self.kind {
            SweepKind::Noise => level_deg,
            // Uniform rounding error of each gimbal angle: step/√12.
            SweepKind::Quantization => level_deg / 12f64.sqrt(),
        };
        Some(injected.max(self.ekf_noise_floor_deg))
    }

    /// The estimators at `level_deg`.
    pub fn estimators_for(&self, level_deg: f64) -> EstimatorsConfig {
        let mut e = self.estimators.clone();
        let sigma = self.ekf_sigma_deg(level_deg);
        if let (Some(ekf), Some(s)) = (&mut e.ekf, sigma) {
            ekf.angle_measurement_std_deg = s;
        }
        e
    }

    /// The setup of one run at `level_deg`. With `random_phase`, the wrist starts at a phase of
    /// the circle drawn from `seed`, so that seeds also sample different quantization patterns.
    pub fn setup_for(&self, level_deg: f64, seed: u64) -> KinematicSetup {
        let mut wrist = self.wrist.clone();
        if self.random_phase {
            wrist.phase = (run_seed(seed, 1, 1) >> 11) as f64 / (1u64 << 53) as f64 * TAU;
        }
        KinematicSetup {
            wrist,
            incision: IncisionMotion::fixed(Point3::from(self.fulcrum)),
            sensor: self.sensor_for(level_deg),
            estimators: self.estimators_for(level_deg).sampled_every(self.dt.get()),
            duration: self.duration,
            dt: self.dt,
        }
    }
}

/// One row of the tidy summary: one run, one estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// `noise` or `quantization`.
    pub experiment: String,
    /// Estimator label.
    pub estimator: String,
    /// Level, degrees.
    pub level_deg: f64,
    /// Index of the seed within the level.
    pub seed_index: usize,
    /// The run's seed.
    pub seed: u64,
    /// σα given to the EKF in this run, degrees.
    pub ekf_sigma_deg: f64,
    /// Mean fulcrum error over the settled window, m.
    pub mean_error_m: f64,
    /// RMS fulcrum error over the settled window, m.
    pub rms_error_m: f64,
    /// Largest fulcrum error over the settled window, m.
    pub max_error_m: f64,
    /// Error at the last step, m.
    pub final_error_m: f64,
    /// Steps of the window without an estimate.
    pub missing_steps: u64,
    /// Measurements this estimator rejected over the run.
    pub rejected: u64,
}

/// Mean and spread over seeds of one estimator at one level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepStat {
    /// Estimator label.
    pub estimator: String,
    /// Level, degrees.
    pub level_deg: f64,
    /// Mean over seeds of the per-run mean error, m.
    pub mean_error_m: f64,
    /// Standard deviation over seeds, m.
    pub std_error_m: f64,
    /// Smallest per-run mean error, m.
    pub min_error_m: f64,
    /// Largest per-run mean error, m.
    pub max_error_m: f64,
    /// Runs.
    pub runs: usize,
}

/// The result of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepResult {
    /// Estimator labels, in bank order.
    pub labels: Vec<String>,
    /// Every run × estimator, in (level, seed, estimator) order.
    pub rows: Vec<SweepRow>,
    /// Per estimator and level.
    pub stats: Vec<SweepStat>,
}

impl SweepResult {
    /// The stat of `estimator` at level index `level`.
    pub fn stat(&self, estimator: &str, level_deg: f64) -> Option<&SweepStat> {
        self.stats
            .iter()
            .find(|s| s.estimator == estimator && s.level_deg == level_deg)
    }
}

/// Runs every level × seed in parallel; `progress` is called once per finished run.
pub fn run_sweep(
    params: &SweepParams,
    out: Option<&OutputOptions>,
    progress: &(dyn Fn() + Sync),
) -> Result<SweepResult, ExperimentError> {
    params.validate()?;
    if let Some(o) = out {
        o.prepare()?;
        write_toml(&o.dir.join("params.toml"), params)?;
    }
    let window = [Window::new("settled", params.window_start, params.duration)];
    let jobs: Vec<(usize, usize)> = (0..params.levels_deg.len())
        .flat_map(|l| (0..params.seeds).map(move |s| (l, s)))
        .collect();
    let runs: Vec<Result<Vec<SweepRow>, ExperimentError>> = jobs
        .par_iter()
        .map(|&(li, si)| {
            let rows = sweep_run(params, out, &window, li, si)?;
            progress();
            Ok(rows)
        })
        .collect();
    let mut rows = Vec::new();
    for r in runs {
        rows.extend(r?);
    }
    let labels: Vec<String> = params
        .estimators_for(params.levels_deg[0])
        .build()?
        .fulcrum_labels()
        .map(str::to_owned)
        .collect();
    let stats = sweep_stats(params, &labels, &rows);
    let result = SweepResult {
        labels,
        rows,
        stats,
    };
    if let Some(o) = out {
        write_sweep_outputs(o, params, &result)?;
    }
    Ok(result)
}

/// One run of a sweep, level `li` and seed `si`: a row per estimator (its trace written when
/// `out` asks for it).
fn sweep_run(
    params: &SweepParams,
    out: Option<&OutputOptions>,
    window: &[Window],
    li: usize,
    si: usize,
) -> Result<Vec<SweepRow>, ExperimentError> {
    let level = params.levels_deg[li];
    let seed = run_seed(params.base_seed, li, si);
    let setup = params.setup_for(level, seed);
    let name = format!("{}_L{li:02}_S{si:02}", params.kind.name());
    let mut trace = match out.filter(|o| o.traces.wants(si)) {
        Some(o) => {
            let sidecar = EstimateConfigFile {
                estimators: setup.estimators.clone(),
                run: Some(run_table(params, level, si, seed)),
            };
            Some(TraceWriter::for_run(
                o,
                &name,
                &sidecar,
                &setup.estimators,
                setup.dt.get(),
            )?)
        }
        None => None,
    };
    let outcome = run_kinematic(&setup, seed, window, 0, trace.as_mut())?;
    let sigma = params.ekf_sigma_deg(level).unwrap_or(f64::NAN);
    Ok(outcome
        .labels
        .iter()
        .enumerate()
        .map(|(j, label)| {
            let s = outcome.stats[0][j];
            SweepRow {
                experiment: params.kind.name().into(),
                estimator: label.clone(),
                level_deg: level,
                seed_index: si,
                seed,
                ekf_sigma_deg: sigma,
                mean_error_m: s.mean,
                rms_error_m: s.rms,
                max_error_m: s.max,
                final_error_m: outcome.final_error[j],
                missing_steps: s.missing,
                rejected: outcome.rejected[j],
            }
        })
        .collect())
}

/// Per level and estimator (`labels`), the spread over seeds of the runs' mean errors.
fn sweep_stats(params: &SweepParams, labels: &[String], rows: &[SweepRow]) -> Vec<SweepStat> {
    let mut stats = Vec::new();
    for &level in &params.levels_deg {
        for label in labels {
            let s = Spread::of(
                rows.iter()
                    .filter(|r| r.level_deg == level && &r.estimator == label)
                    .map(|r| r.mean_error_m),
            );
            stats.push(SweepStat {
                estimator: label.clone(),
                level_deg: level,
                mean_error_m: s.mean,
                std_error_m: s.std,
                min_error_m: s.min,
                max_error_m: s.max,
                runs: s.n,
            });
        }
    }
    stats
}

/// `summary.csv`, `stats.csv` and, when asked, the figure (Fig. 3a or 3b).
fn write_sweep_outputs(
    o: &OutputOptions,
    params: &SweepParams,
    result: &SweepResult,
) -> Result<(), ExperimentError> {
    write_rows(&o.dir.join("summary.csv"), &result.rows)?;
    write_rows(&o.dir.join("stats.csv"), &result.stats)?;
    if !o.plots {
        return Ok(());
    }
    let (file, caption, x_desc) = match params.kind {
        SweepKind::Noise => (
            "fig3a.png",
            "Fig. 3a: fulcrum error vs. Gaussian orientation noise",
            "Gaussian noise σ [°]",
        ),
        SweepKind::Quantization => (
            "fig3b.png",
            "Fig. 3b: fulcrum error vs. orientation quantization",
            "quantization step [°]",
        ),
    };
    let curves: Vec<SweepCurve<'_>> = result
        .labels
        .iter()
        .map(|l| SweepCurve {
            label: l,
            points: result
                .stats
                .iter()
                .filter(|s| &s.estimator == l)
                .map(|s| (s.level_deg, s.mean_error_m, s.std_error_m))
                .collect(),
        })
        .collect();
    plot_sweep(&o.dir.join(file), caption, x_desc, &curves)
}

fn run_table(params: &SweepParams, level: f64, seed_index: usize, seed: u64) -> toml::Table {
    let mut t = toml::Table::new();
    t.insert("experiment".into(), params.kind.name().into());
    t.insert("level_deg".into(), level.into());
    t.insert("seed_index".into(), (seed_index as i64).into());
    // TOML integers are i64: the seed is stored as text so every u64 survives.
    t.insert("seed".into(), seed.to_string().into());
    t
}

pub use crate::output::write_rows;
