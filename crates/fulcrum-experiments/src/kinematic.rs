//! The kinematic experiment of Sec. V-A: steps 6–8 of the loop on a prescribed wrist motion,
//! without physics. The wrist follows a circle, the instrument passes through the incision, the
//! orientation sensor perturbs the direction, the estimators run.

use crate::ExperimentError;
use crate::stats::ErrorAccumulator as Accumulator;
pub use crate::stats::ErrorStats;
use crate::trace::TraceWriter;
use fulcrum_estimation::{EstimatorBank, Sample};
use fulcrum_sim::{DirectionSensor, EstimatorsConfig, IncisionMotion, WristCircle};
use nalgebra::{Unit, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Everything one kinematic run needs besides its seed.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicSetup {
    /// Wrist trajectory.
    pub wrist: WristCircle,
    /// Where the incision is over time.
    pub incision: IncisionMotion,
    /// Orientation sensor.
    pub sensor: DirectionSensor,
    /// Estimators.
    pub estimators: EstimatorsConfig,
    /// Simulated time, s.
    pub duration: f64,
    /// Step, s (the scene's type: in [1e-6, 0.1] s).
    pub dt: fulcrum_sim::range::TimeStep,
}

/// A named time window over which errors are summarised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Window {
    /// Name (a CSV column prefix).
    pub name: String,
    /// Start, s (inclusive).
    pub start: f64,
    /// End, s (inclusive).
    pub end: f64,
}

impl Window {
    /// A window from `start` to `end`.
    pub fn new(name: &str, start: f64, end: f64) -> Self {
        Self {
            name: name.into(),
            start,
            end,
        }
    }
}

/// Error time series of every output, decimated for plotting.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ErrorSeries {
    /// Times, s.
    pub t: Vec<f64>,
    /// Per output (same order as labels), the error at each time, m (NaN: no estimate yet).
    pub errors: Vec<Vec<f64>>,
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Fulcrum output labels, in bank order.
    pub labels: Vec<String>,
    /// `stats[w][j]`: window `w`, output `j`.
    pub stats: Vec<Vec<ErrorStats>>,
    /// Final error per output, m (NaN without an estimate).
    pub final_error: Vec<f64>,
    /// Rejected measurements per output.
    pub rejected: Vec<u64>,
    /// Samples skipped as invalid (dropouts).
    pub invalid_samples: u64,
    /// Decimated error series.
    pub series: ErrorSeries,
}

/// The setup's estimator bank, once its motions, duration and sample rate are checked.
fn checked_bank(setup: &KinematicSetup) -> Result<EstimatorBank, ExperimentError> {
    setup.wrist.validate()?;
    setup.incision.validate()?;
    if !(setup.duration > 0.0) {
        return Err(ExperimentError::param("duration", setup.duration, "> 0 s"));
    }
    let rate = setup
        .estimators
        .rate_for_step(setup.dt.get())
        .map_err(|(value, requirement)| {
            ExperimentError::param("estimators.sample_rate_hz", value, requirement)
        })?;
    Ok(setup
        .estimators
        .build_for(setup.estimators.instrument_length(), rate)?)
}

/// Runs one kinematic experiment. `series_every` decimates the error series (0: none); `trace`
/// receives every step.
pub fn run_kinematic(
    setup: &KinematicSetup,
    seed: u64,
    windows: &[Window],
    series_every: usize,
    mut trace: Option<&mut TraceWriter>,
) -> Result<RunOutcome, ExperimentError> {
    let mut bank = checked_bank(setup)?;
    let labels: Vec<String> = bank.fulcrum_labels().map(str::to_owned).collect();
    let n_out = labels.len();
    let mut acc = vec![vec![Accumulator::default(); n_out]; windows.len()];
    let mut series = ErrorSeries {
        t: Vec::new(),
        errors: vec![Vec::new(); n_out],
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dt = setup.dt.get();
    let steps = fulcrum_sim::run::steps_in(setup.duration, dt);
    let mut errors = vec![None; n_out];
    for k in 0..=steps {
        // Time from the step count, never accumulated.
        let t = k as f64 * dt;
        let p = setup.wrist.position_world(t);
        let f = setup.incision.position_world(t);
        let dir_true = Unit::new_normalize(f - p);
        let dir = setup
            .sensor
            .read(&dir_true, &mut rng)
            .map_or(Vector3::repeat(f64::NAN), |d| d.into_inner());
        let sample = Sample {
            t,
            p_world: p.coords,
            dir_world: dir,
        };
        // An invalid sample (dropout) is counted by the bank and every estimate holds.
        let _ = bank.update(&sample);
        for (e, o) in errors.iter_mut().zip(bank.outputs()) {
            *e = o.fulcrum_world.map(|est| (est - f).norm());
        }
        for (w, a) in windows.iter().zip(acc.iter_mut()) {
            if t >= w.start && t <= w.end {
                a.iter_mut().zip(&errors).for_each(|(a, e)| a.push(*e));
            }
        }
        if series_every > 0 && k % series_every as u64 == 0 {
            series.t.push(t);
            for (s, e) in series.errors.iter_mut().zip(&errors) {
                s.push(e.unwrap_or(f64::NAN));
            }
        }
        if let Some(tr) = trace.as_deref_mut() {
            tr.write(&sample, &p, &f, bank.outputs())?;
        }
    }
    if let Some(tr) = trace {
        tr.flush()?;
    }
    Ok(RunOutcome {
        labels,
        stats: acc
            .iter()
            .map(|a| a.iter().map(Accumulator::stats).collect())
            .collect(),
        final_error: errors.iter().map(|e| e.unwrap_or(f64::NAN)).collect(),
        rejected: bank.outputs().iter().map(|o| o.rejected).collect(),
        invalid_samples: bank.stats().invalid,
        series,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fulcrum_estimation::{DongLeastSquares, DongParams, FulcrumEstimator, Measurement};
    use nalgebra::Point3;

    #[test]
    fn the_largest_dong_buffer_is_full_before_the_default_window() {
        // The sweeps summarise [4 s, 6 s]; Fig. 3a needs every buffer full by then.
        let circle = WristCircle::default();
        let mut dong = DongLeastSquares::new(DongParams {
            buffer_len: 100,
            ..DongParams::default()
        })
        .expect("valid");
        let mut full_at = None;
        for k in 0..6000 {
            let t = k as f64 * 1e-3;
            let p = circle.position_world(t);
            dong.update(&Measurement::new(t, p, Point3::origin() - p).expect("valid"));
            if dong.is_full() && full_at.is_none() {
                full_at = Some(t);
            }
        }
        // 5 mm gate at 0.236 m/s: an axis every 21 ms, 100 axes in ≈ 2.1 s.
        let full_at = full_at.expect("fills");
        assert!(full_at > 2.0 && full_at < 2.3, "{full_at}");
    }
}
