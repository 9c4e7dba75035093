//! Mean and spread over seeds.

use serde::{Deserialize, Serialize};

/// Mean, sample standard deviation, extremes and count of a set of values (NaN values are left
/// out and counted).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for a single value).
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Values used.
    pub n: usize,
}

impl Spread {
    /// The spread of `values` (NaN for an empty or all-NaN set).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().filter(|x| !x.is_nan()).collect();
        let n = v.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                std: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
                n,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Self {
            mean,
            std: var.sqrt(),
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            n,
        }
    }
}

/// Summary of an error signal over a window (m for distances): what [`ErrorAccumulator`] gives.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Mean distance from the true fulcrum.
    pub mean: f64,
    /// Root mean square distance.
    pub rms: f64,
    /// Largest distance.
    pub max: f64,
    /// Steps in the window with an estimate.
    pub samples: u64,
    /// Steps in the window without one.
    pub missing: u64,
}

/// Running mean, RMS and maximum of an error signal that may be missing at some steps; no
/// allocation, one per estimator and window in the 1 kHz loops.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct ErrorAccumulator {
    sum: f64,
    sum_sq: f64,
    max: f64,
    n: u64,
    missing: u64,
}

impl ErrorAccumulator {
    /// Adds one step's error, or counts it missing.
    pub fn push(&mut self, e: Option<f64>) {
        match e {
            Some(e) => {
                self.sum += e;
                self.sum_sq += e * e;
                // The first value sets the maximum (signed signals can stay below zero).
                self.max = if self.n == 0 { e } else { self.max.max(e) };
                self.n += 1;
            }
            None => self.missing += 1,
        }
    }

    /// The summary so far (NaN statistics before the first value).
    pub fn stats(&self) -> ErrorStats {
        let n = self.n as f64;
        ErrorStats {
            mean: if self.n > 0 { self.sum / n } else { f64::NAN },
            rms: if self.n > 0 {
                (self.sum_sq / n).sqrt()
            } else {
                f64::NAN
            },
            max: if self.n > 0 { self.max } else { f64::NAN },
            samples: self.n,
            missing: self.missing,
        }
    }
}

/// A run's seed (a haptic trial's, a sweep's point's, an env's episode's) from the experiment's base seed and the run's indices (SplitMix64 finaliser):
/// every run draws from its own stream, so parallel runs give the same numbers as serial ones.
pub fn run_seed(base: u64, level: usize, repetition: usize) -> u64 {
    let mut z = base
        ^ (level as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (repetition as u64).wrapping_mul(0xD1B5_4A32_D192_ED69);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form() {
        let s = Spread::of([1.0, 2.0, 3.0, 4.0, f64::NAN]);
        assert_eq!(s.n, 4);
        assert_eq!(s.mean, 2.5);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max), (1.0, 4.0));
        assert!(Spread::of([]).mean.is_nan());
    }

    #[test]
    fn seeds_differ_per_run_and_repeat() {
        assert_eq!(run_seed(1, 2, 3), run_seed(1, 2, 3));
        assert_ne!(run_seed(1, 2, 3), run_seed(1, 3, 2));
        assert_ne!(run_seed(1, 0, 0), run_seed(2, 0, 0));
    }
}
