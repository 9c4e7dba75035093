//! Fig. 3c/3d: the instrument held still from 10 s to 13 s while the fulcrum moves 5 cm sideways.

use crate::ExperimentError;
use crate::kinematic::{KinematicSetup, RunOutcome, Window, run_kinematic};
use crate::output::OutputOptions;
use crate::output::write_rows;
use crate::plot::plot_series;
use crate::replay::{EstimateConfigFile, write_toml};
use crate::stats::run_seed;
use crate::sweep::{EKF_SIGMA_FLOOR_DEG, paper_fulcrum_estimators};
use crate::trace::TraceWriter;
use fulcrum_sim::{DirectionSensor, EstimatorsConfig, IncisionMotion, WristCircle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of the moving-fulcrum experiment; the defaults are Sec. V-C.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingFulcrumParams {
    /// Runs, each with its own seed.
    pub seeds: usize,
    /// Base seed.
    pub base_seed: u64,
    /// Simulated time, s.
    pub duration: f64,
    /// Step, s (the scene's type: in [1e-6, 0.1] s).
    pub dt: fulcrum_sim::range::TimeStep,
    /// Isotropic orientation noise σ, degrees.
    pub noise_std_deg: f64,
    /// The wrist is held still over `[hold[0], hold[1]]`, s.
    pub hold: [f64; 2],
    /// The fulcrum moves over `[move_window[0], move_window[1]]`, s (inside the hold).
    pub move_window: [f64; 2],
    /// How far the fulcrum moves, world frame, m.
    pub displacement: [f64; 3],
    /// Wrist circle (its holds are set from `hold`).
    pub wrist: WristCircle,
    /// Fulcrum before it moves, world frame, m.
    pub fulcrum: [f64; 3],
    /// Set the EKF's σα to the injected noise, floored at `ekf_noise_floor_deg` (default:
    /// true); otherwise keep the σα of `estimators` (what `--config` gives).
    #[serde(default = "matched_default")]
    pub ekf_matched_noise: bool,
    /// Smallest σα given to the EKF when matched, degrees (default: the sweeps' floor, 0.05).
    #[serde(default = "floor_default")]
    pub ekf_noise_floor_deg: f64,
    /// Estimators (the EKF's σα is set to `noise_std_deg` when `ekf_matched_noise`).
    pub estimators: EstimatorsConfig,
    /// An estimate counts as recovered once its error drops below this, m.
    pub recovered_below: f64,
}

fn matched_default() -> bool {
    true
}
fn floor_default() -> f64 {
    EKF_SIGMA_FLOOR_DEG
}

impl Default for MovingFulcrumParams {
    fn default() -> Self {
        Self {
            seeds: 5,
            base_seed: 2018,
            duration: 20.0,
            dt: fulcrum_sim::range::TimeStep::of(1e-3),
            noise_std_deg: 0.2,
            hold: [10.0, 13.0],
            move_window: [10.5, 12.5],
            displacement: [0.05, 0.0, 0.0],
            wrist: WristCircle::default(),
            fulcrum: [0.0; 3],
            ekf_matched_noise: true,
            ekf_noise_floor_deg: EKF_SIGMA_FLOOR_DEG,
            estimators: paper_fulcrum_estimators(),
            recovered_below: 0.01,
        }
    }
}

impl MovingFulcrumParams {
    /// Checks the parameters before anything runs.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        if self.seeds == 0 {
            return Err(ExperimentError::param("--seeds", 0, "≥ 1"));
        }
        if !(self.noise_std_deg >= 0.0 && self.noise_std_deg.is_finite()) {
            return Err(ExperimentError::param(
                "--noise-std-deg",
                self.noise_std_deg,
                "finite and ≥ 0",
            ));
        }
        let [h0, h1] = self.hold;
        let [m0, m1] = self.move_window;
        if !(0.0 <= h0 && h0 <= m0 && m0 < m1 && m1 <= h1 && h1 < self.duration) {
            return Err(ExperimentError::param(
                "hold/move-window",
                format!(
                    "hold {:?}, move {:?}, duration {}",
                    self.hold, self.move_window, self.duration
                ),
                "0 ≤ hold start ≤ move start < move end ≤ hold end < duration",
            ));
        }
        if !(self.ekf_noise_floor_deg > 0.0 && self.ekf_noise_floor_deg.is_finite()) {
            return Err(ExperimentError::param(
                "ekf_noise_floor_deg",
                self.ekf_noise_floor_deg,
                "finite and > 0",
            ));
        }
        self.setup().estimators.build()?;
        Ok(())
    }

    /// The run's setup.
    pub fn setup(&self) -> KinematicSetup {
        let mut estimators = self.estimators.clone();
        if let Some(ekf) = &mut estimators.ekf
            && self.ekf_matched_noise
        {
            ekf.angle_measurement_std_deg = self.noise_std_deg.max(self.ekf_noise_floor_deg);
        }
        KinematicSetup {
            wrist: WristCircle {
                holds: vec![self.hold],
                ..self.wrist.clone()
            },
            incision: IncisionMotion::Ramp {
                at: self.fulcrum,
                displacement: self.displacement,
                t_start: self.move_window[0],
                t_end: self.move_window[1],
            },
            sensor: DirectionSensor {
                noise_std: self.noise_std_deg.to_radians(),
                ..DirectionSensor::default()
            },
            estimators: estimators.sampled_every(self.dt.get()),
            duration: self.duration,
            dt: self.dt,
        }
    }

    fn windows(&self) -> [Window; 4] {
        [
            Window::new("before", self.hold[0] - 2.0, self.hold[0]),
            Window::new("hold", self.hold[0], self.hold[1]),
            Window::new("late_hold", self.move_window[1], self.hold[1]),
            Window::new("end", self.duration - 2.0, self.duration),
        ]
    }
}

/// One row per run and estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovingRow {
    /// Always `moving-fulcrum`.
    pub experiment: String,
    /// Estimator label.
    pub estimator: String,
    /// Index of the seed.
    pub seed_index: usize,
    /// The run's seed.
    pub seed: u64,
    /// Mean error over the 2 s before the hold, m.
    pub before_mean_error_m: f64,
    /// Largest error during the hold, m.
    pub hold_max_error_m: f64,
    /// Mean error between the end of the fulcrum's move and the end of the hold, m.
    pub late_hold_mean_error_m: f64,
    /// Mean error over the last 2 s, m.
    pub end_mean_error_m: f64,
    /// Time after the end of the move until the error first falls below `recovered_below`, s
    /// (NaN: never).
    pub recovery_time_s: f64,
}

/// The result: per-run rows and the first run's error series (for the figures).
#[derive(Debug, Clone, PartialEq)]
pub struct MovingResult {
    /// Rows, in (seed, estimator) order.
    pub rows: Vec<MovingRow>,
    /// The first seed's full outcome.
    pub first_run: RunOutcome,
}

impl MovingResult {
    /// Rows of one estimator.
    pub fn rows_of<'a>(&'a self, estimator: &'a str) -> impl Iterator<Item = &'a MovingRow> + 'a {
        self.rows.iter().filter(move |r| r.estimator == estimator)
    }
}

/// Runs every seed in parallel; `progress` is called once per finished run.
pub fn run_moving_fulcrum(
    params: &MovingFulcrumParams,
    out: Option<&OutputOptions>,
    progress: &(dyn Fn() + Sync),
) -> Result<MovingResult, ExperimentError> {
    params.validate()?;
    if let Some(o) = out {
        o.prepare()?;
        write_toml(&o.dir.join("params.toml"), params)?;
    }
    let setup = params.setup();
    let windows = params.windows();
    let outcomes: Vec<Result<(u64, RunOutcome), ExperimentError>> = (0..params.seeds)
        .into_par_iter()
        .map(|si| {
            let run = moving_run(&setup, &windows, params.base_seed, out, si)?;
            progress();
            Ok(run)
        })
        .collect();
    let mut rows = Vec::new();
    let mut first = None;
    for (si, o) in outcomes.into_iter().enumerate() {
        let (seed, outcome) = o?;
        rows.extend(moving_rows(params, si, seed, &outcome));
        if first.is_none() {
            first = Some(outcome);
        }
    }
    let first_run = first.ok_or_else(|| ExperimentError::param("--seeds", 0, "≥ 1"))?;
    if let Some(o) = out {
        write_rows(&o.dir.join("summary.csv"), &rows)?;
        if o.plots {
            plot_moving(o, params, &first_run)?;
        }
    }
    Ok(MovingResult { rows, first_run })
}

/// The run of seed index `si` (its trace written when `out` asks for it): its seed and outcome.
fn moving_run(
    setup: &KinematicSetup,
    windows: &[Window],
    base_seed: u64,
    out: Option<&OutputOptions>,
    si: usize,
) -> Result<(u64, RunOutcome), ExperimentError> {
    let seed = run_seed(base_seed, 0, si);
    let mut trace = match out.filter(|o| o.traces.wants(si)) {
        Some(o) => {
            let name = format!("moving-fulcrum_S{si:02}");
            let mut run = toml::Table::new();
            run.insert("experiment".into(), "moving-fulcrum".into());
            run.insert("seed_index".into(), (si as i64).into());
            run.insert("seed".into(), seed.to_string().into());
            let sidecar = EstimateConfigFile {
                estimators: setup.estimators.clone(),
                run: Some(run),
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
    let outcome = run_kinematic(setup, seed, windows, 10, trace.as_mut())?;
    Ok((seed, outcome))
}

/// A run's row per estimator: the windows' errors and the time to recover after the move.
fn moving_rows(
    params: &MovingFulcrumParams,
    si: usize,
    seed: u64,
    outcome: &RunOutcome,
) -> Vec<MovingRow> {
    let mut rows = Vec::new();
    for (j, label) in outcome.labels.iter().enumerate() {
        let recovery = outcome
            .series
            .t
            .iter()
            .zip(&outcome.series.errors[j])
            .find(|(t, e)| **t >= params.move_window[1] && **e < params.recovered_below)
            .map_or(f64::NAN, |(t, _)| t - params.move_window[1]);
        rows.push(MovingRow {
            experiment: "moving-fulcrum".into(),
            estimator: label.clone(),
            seed_index: si,
            seed,
            before_mean_error_m: outcome.stats[0][j].mean,
            hold_max_error_m: outcome.stats[1][j].max,
            late_hold_mean_error_m: outcome.stats[2][j].mean,
            end_mean_error_m: outcome.stats[3][j].mean,
            recovery_time_s: recovery,
        });
    }
    rows
}

/// Fig. 3c (the whole run) and 3d (a close-up around the fulcrum's move) of the first run.
fn plot_moving(
    o: &OutputOptions,
    params: &MovingFulcrumParams,
    first_run: &RunOutcome,
) -> Result<(), ExperimentError> {
    let s = &first_run.series;
    let curves: Vec<(&str, &[f64])> = first_run
        .labels
        .iter()
        .zip(&s.errors)
        .map(|(l, e)| (l.as_str(), e.as_slice()))
        .collect();
    let dmax = nalgebra::Vector3::from(params.displacement).norm();
    plot_series(
        &o.dir.join("fig3c.png"),
        "Fig. 3c: fulcrum error, fulcrum moved during a hold",
        &s.t,
        &curves,
        (0.0, params.duration),
        0.1,
    )?;
    plot_series(
        &o.dir.join("fig3d.png"),
        "Fig. 3d: close-up around the fulcrum motion",
        &s.t,
        &curves,
        (
            (params.hold[0] - 1.0).max(0.0),
            (params.hold[1] + 3.0).min(params.duration),
        ),
        dmax * 1.3,
    )
}
