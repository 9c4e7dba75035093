//! The "unsafe contact" measure of a simulated subject: the RMS, over a sliding window, of a
//! signal band-passed to the frequencies a person feels as vibration rather than as the task's
//! own slow motion.

use super::{Perception, StopReason};
use crate::range::NonNegative;
use fulcrum_estimation::{Butterworth2, ParamError};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Which signal the subject judges unsafe when it vibrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopSignal {
    /// The wall force the robot renders at the handle (felt), N.
    HandleForce,
    /// The tip's position (seen on the endoscope), m.
    TipPosition,
}

/// When the contact becomes unsafe: the windowed RMS of the band-passed signal above a
/// threshold while sliding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StopCriterion {
    /// The signal (default: `handle-force`).
    pub signal: StopSignal,
    /// Band felt as vibration, Hz (default: [5, 100]).
    pub band_hz: [f64; 2],
    /// RMS window, s (default: 0.2).
    pub window: f64,
    /// Threshold, in the signal's unit (default: 1.0 N).
    pub threshold: f64,
    /// Time after the slide starts before the criterion applies, s (default: 0.5).
    pub grace: f64,
}

impl Default for StopCriterion {
    fn default() -> Self {
        Self {
            signal: StopSignal::HandleForce,
            band_hz: [5.0, 100.0],
            window: 0.2,
            threshold: 1.0,
            grace: 0.5,
        }
    }
}

/// Band-passed windowed RMS of a 3-vector signal (the norm of the band-passed vector).
#[derive(Debug, Clone)]
pub struct VibrationMonitor {
    high_pass: Butterworth2,
    low_pass: Butterworth2,
    window: usize,
    squares: VecDeque<f64>,
    sum: f64,
}

impl VibrationMonitor {
    /// A monitor of the band `[low_hz, high_hz]` (second-order Butterworth high-pass then
    /// low-pass) over a window of `window_s` seconds, fed at `sample_rate_hz`.
    pub fn new(
        low_hz: f64,
        high_hz: f64,
        window_s: f64,
        sample_rate_hz: f64,
    ) -> Result<Self, ParamError> {
        if !(high_hz > low_hz) {
            return Err(ParamError::OutOfRange {
                field: "band_hz",
                value: high_hz,
                requirement: "an upper edge above the lower edge ([low, high] Hz)",
            });
        }
        let window = (window_s * sample_rate_hz).round();
        if !(2.0..1e7).contains(&window) {
            return Err(ParamError::OutOfRange {
                field: "window",
                value: window_s,
                requirement: "at least two samples and at most 1e7 samples long",
            });
        }
        Ok(Self {
            high_pass: Butterworth2::high_pass(low_hz, sample_rate_hz)?,
            low_pass: Butterworth2::low_pass(high_hz, sample_rate_hz)?,
            window: window as usize,
            // One more than the window: a sample is pushed before the oldest is popped.
            squares: VecDeque::with_capacity(window as usize + 1),
            sum: 0.0,
        })
    }

    /// Feeds one sample; returns the RMS over the window once the window is full. A non-finite
    /// sample is skipped (it would poison the filters).
    pub fn push(&mut self, x: &Vector3<f64>) -> Option<f64> {
        if x.iter().all(|v| v.is_finite()) {
            let y = self.low_pass.filter(&self.high_pass.filter(x));
            let s = y.norm_squared();
            self.squares.push_back(s);
            self.sum += s;
            if self.squares.len() > self.window {
                self.sum -= self.squares.pop_front().unwrap_or(0.0);
            }
        }
        self.rms()
    }

    /// The RMS over the last full window, if there is one.
    pub fn rms(&self) -> Option<f64> {
        (self.squares.len() == self.window).then(|| (self.sum.max(0.0) / self.window as f64).sqrt())
    }

    /// Forgets the history (the filters prime again on the next sample).
    pub fn reset(&mut self) {
        self.high_pass.reset();
        self.low_pass.reset();
        self.squares.clear();
        self.sum = 0.0;
    }
}

/// A hand's unsafe-contact stop ([`StopCriterion`]): the vibration measure, fed every step (its
/// filters settle before the task), judged once the task has run the criterion's grace time. The
/// scripted subject's (from its slide's start) and a live hand's (from the first step the robot
/// renders a force at the handle) are the same measure.
#[derive(Debug, Clone)]
pub struct UnsafeWatch {
    monitor: VibrationMonitor,
    criterion: StopCriterion,
}

impl UnsafeWatch {
    /// The watch of `criterion` at control period `dt` s; a field out of range is named as
    /// `agent.stop.<field>`.
    pub fn new(criterion: StopCriterion, dt: f64) -> Result<Self, ParamError> {
        for (field, v) in [
            ("agent.stop.grace", criterion.grace),
            ("agent.stop.threshold", criterion.threshold),
        ] {
            if !NonNegative::contains(v) {
                return Err(ParamError::OutOfRange {
                    field,
                    value: v,
                    requirement: NonNegative::REQUIREMENT,
                });
            }
        }
        let [low, high] = criterion.band_hz;
        let monitor =
            VibrationMonitor::new(low, high, criterion.window, 1.0 / dt).map_err(|e| {
                ParamError::OutOfRange {
                    field: if e.field() == "window" {
                        "agent.stop.window"
                    } else {
                        "agent.stop.band_hz"
                    },
                    value: e.value(),
                    requirement: e.requirement(),
                }
            })?;
        Ok(Self { monitor, criterion })
    }

    /// The criterion watched.
    pub fn criterion(&self) -> &StopCriterion {
        &self.criterion
    }

    /// Feeds the step's signal from `p`; `in_task_s`: how long the task has run (`None`: not
    /// in it). The stop, when the measure is above the threshold after the grace time.
    pub fn push(&mut self, p: &Perception, in_task_s: Option<f64>) -> Option<StopReason> {
        let signal = match self.criterion.signal {
            StopSignal::HandleForce => p.haptic_force_world,
            StopSignal::TipPosition => p.tip_world.coords,
        };
        let value = self.monitor.push(&signal)?;
        let c = &self.criterion;
        (in_task_s.is_some_and(|s| s >= c.grace) && value > c.threshold).then_some(
            StopReason::Unsafe {
                value,
                threshold: c.threshold,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rms_of_sine(freq_hz: f64, amplitude: f64, offset: f64) -> f64 {
        let mut m = VibrationMonitor::new(5.0, 100.0, 0.5, 1000.0).expect("valid");
        let mut last = 0.0;
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let x = offset + amplitude * (std::f64::consts::TAU * freq_hz * t).sin();
            if let Some(r) = m.push(&Vector3::new(0.0, x, 0.0)) {
                last = r;
            }
        }
        last
    }

    #[test]
    fn an_in_band_sine_has_its_rms() {
        // 30 Hz is well inside 5–100 Hz (gain 0.986 · 0.9996 for the two second-order edges).
        let r = rms_of_sine(30.0, 2.0, 0.0);
        assert!((r - 2.0 / 2f64.sqrt()).abs() < 0.03, "{r}");
    }

    #[test]
    fn slow_motion_and_a_constant_offset_are_not_vibration() {
        // 0.5 Hz, a decade below the band: gain ≈ (0.5/5)² = 0.01.
        let r = rms_of_sine(0.5, 2.0, 10.0);
        assert!(r < 0.03, "{r}");
    }

    #[test]
    fn nan_samples_are_skipped() {
        let mut m = VibrationMonitor::new(5.0, 100.0, 0.01, 1000.0).expect("valid");
        for k in 0..100 {
            let x = if k % 7 == 0 {
                f64::NAN
            } else {
                (k as f64 * 0.2).sin()
            };
            m.push(&Vector3::new(x, 0.0, 0.0));
        }
        assert!(m.rms().expect("full").is_finite());
    }

    #[test]
    fn bad_bands_are_refused() {
        assert!(VibrationMonitor::new(50.0, 10.0, 0.2, 1000.0).is_err());
        assert!(VibrationMonitor::new(5.0, 600.0, 0.2, 1000.0).is_err());
        assert!(VibrationMonitor::new(5.0, 100.0, 0.0, 1000.0).is_err());
    }
}
