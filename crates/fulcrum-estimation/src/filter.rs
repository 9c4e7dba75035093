//! Causal low-pass filtering of the measured direction (tip estimator 2 of Sec. V-D).

use crate::Measurement;
use crate::error::{ParamError, positive};
use nalgebra::{Unit, Vector3};

/// A second-order Butterworth low-pass or high-pass on 3-vectors (bilinear transform with
/// pre-warping), in direct form I. The first input primes the state to the steady state of a
/// constant input, so there is no start-up transient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth2 {
    b: [f64; 3],
    a: [f64; 2],
    x1: Vector3<f64>,
    x2: Vector3<f64>,
    y1: Vector3<f64>,
    y2: Vector3<f64>,
    primed: bool,
}

impl Butterworth2 {
    /// A low-pass with cut-off `cutoff_hz` at a sample rate of `sample_rate_hz`
    /// (cut-off below Nyquist).
    pub fn low_pass(cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self, ParamError> {
        let (k, norm, a) = Self::poles(cutoff_hz, sample_rate_hz)?;
        let b0 = k * k * norm;
        Ok(Self::with_coefficients([b0, 2.0 * b0, b0], a))
    }

    /// A high-pass with cut-off `cutoff_hz` at a sample rate of `sample_rate_hz`
    /// (cut-off below Nyquist).
    pub fn high_pass(cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self, ParamError> {
        let (_, norm, a) = Self::poles(cutoff_hz, sample_rate_hz)?;
        Ok(Self::with_coefficients([norm, -2.0 * norm, norm], a))
    }

    fn with_coefficients(b: [f64; 3], a: [f64; 2]) -> Self {
        Self {
            b,
            a,
            x1: Vector3::zeros(),
            x2: Vector3::zeros(),
            y1: Vector3::zeros(),
            y2: Vector3::zeros(),
            primed: false,
        }
    }

    /// Pre-warped `k = tan(π f_c / f_s)`, the normalisation and the denominator shared by the
    /// low-pass and the high-pass.
    fn poles(cutoff_hz: f64, sample_rate_hz: f64) -> Result<(f64, f64, [f64; 2]), ParamError> {
        positive("cutoff_hz", cutoff_hz)?;
        positive("sample_rate_hz", sample_rate_hz)?;
        if cutoff_hz >= 0.5 * sample_rate_hz {
            return Err(ParamError::OutOfRange {
                field: "cutoff_hz",
                value: cutoff_hz,
                requirement: "below half the sample rate",
            });
        }
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let sqrt2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + sqrt2 * k + k * k);
        Ok((
            k,
            norm,
            [2.0 * (k * k - 1.0) * norm, (1.0 - sqrt2 * k + k * k) * norm],
        ))
    }

    /// Filters one sample.
    pub fn filter(&mut self, x: &Vector3<f64>) -> Vector3<f64> {
        if !self.primed {
            // Steady state of a constant input: the output is the input times the DC gain
            // (1 for the low-pass, 0 for the high-pass).
            let dc = (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1]);
            let y = x * dc;
            (self.x1, self.x2, self.y1, self.y2) = (*x, *x, y, y);
            self.primed = true;
        }
        let y = x * self.b[0] + self.x1 * self.b[1] + self.x2 * self.b[2]
            - self.y1 * self.a[0]
            - self.y2 * self.a[1];
        (self.x2, self.x1) = (self.x1, *x);
        (self.y2, self.y1) = (self.y1, y);
        y
    }

    /// Magnitude of the frequency response at `freq_hz` for sample rate `sample_rate_hz`.
    pub fn gain_at(&self, freq_hz: f64, sample_rate_hz: f64) -> f64 {
        let w = std::f64::consts::TAU * freq_hz / sample_rate_hz;
        let z1 = nalgebra::Complex::from_polar(1.0, -w);
        let z2 = z1 * z1;
        let num = z1 * self.b[1] + z2 * self.b[2] + self.b[0];
        let den = z1 * self.a[0] + z2 * self.a[1] + 1.0;
        (num / den).norm()
    }

    /// Forgets the state (the next input primes it again).
    pub fn reset(&mut self) {
        self.primed = false;
    }
}

/// The measured direction, low-passed component-wise and renormalised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredDirection {
    filter: Butterworth2,
    current: Option<Unit<Vector3<f64>>>,
}

impl FilteredDirection {
    /// Cut-off of the paper's filtered tip estimator, Hz.
    pub const PAPER_CUTOFF_HZ: f64 = 10.0;

    /// A direction filter with the given Butterworth cut-off and sample rate.
    pub fn new(cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self, ParamError> {
        Ok(Self {
            filter: Butterworth2::low_pass(cutoff_hz, sample_rate_hz)?,
            current: None,
        })
    }

    /// Filters the measurement's direction; keeps the previous output if the filtered vector
    /// vanishes (a direction reversal within one filter time constant).
    pub fn update(&mut self, m: &Measurement) -> Option<Unit<Vector3<f64>>> {
        let y = self.filter.filter(&m.dir_world().into_inner());
        if let Some(u) = Unit::try_new(y, 1e-9) {
            self.current = Some(u);
        }
        self.current
    }

    /// The last filtered direction.
    pub fn direction_world(&self) -> Option<Unit<Vector3<f64>>> {
        self.current
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        self.filter.reset();
        self.current = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_gains_are_the_closed_form() {
        let fs = 1000.0;
        let f = Butterworth2::low_pass(10.0, fs).expect("valid");
        assert!((f.gain_at(0.0, fs) - 1.0).abs() < 1e-12);
        // Pre-warped bilinear transform: exactly −3 dB at the cut-off.
        assert!((f.gain_at(10.0, fs) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        // Second order: −40 dB/decade well above the cut-off (analog |H| = 1/√(1+(f/fc)⁴)).
        let g100 = f.gain_at(100.0, fs);
        assert!((g100 - 1.0 / (1.0f64 + 1e4).sqrt()).abs() < 2e-3, "{g100}");
    }

    #[test]
    fn sinusoid_through_the_filter_has_the_predicted_amplitude() {
        let fs = 1000.0;
        let mut f = Butterworth2::low_pass(10.0, fs).expect("valid");
        let expected = f.gain_at(20.0, fs);
        let mut peak: f64 = 0.0;
        for k in 0..4000 {
            let x = (std::f64::consts::TAU * 20.0 * k as f64 / fs).sin();
            let y = f.filter(&Vector3::new(x, 0.0, 0.0)).x;
            if k > 2000 {
                peak = peak.max(y.abs());
            }
        }
        assert!((peak - expected).abs() < 1e-3, "{peak} vs {expected}");
    }

    #[test]
    fn primed_filter_passes_a_constant_unchanged() {
        let mut f = FilteredDirection::new(10.0, 1000.0).expect("valid");
        let m = Measurement::new(
            0.0,
            nalgebra::Point3::origin(),
            Vector3::new(0.0, 0.6, -0.8),
        )
        .expect("valid");
        for _ in 0..10 {
            let u = f.update(&m).expect("direction");
            assert!((u.into_inner() - Vector3::new(0.0, 0.6, -0.8)).norm() < 1e-12);
        }
    }

    #[test]
    fn high_pass_gains_are_the_closed_form_and_a_constant_is_removed() {
        let fs = 1000.0;
        let mut f = Butterworth2::high_pass(5.0, fs).expect("valid");
        assert!(f.gain_at(0.0, fs) < 1e-12);
        assert!((f.gain_at(5.0, fs) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        // Analog |H| = (f/fc)² / √(1+(f/fc)⁴): 0.0099 at fc / 10.
        let g = f.gain_at(0.5, fs);
        assert!((g - 0.01 / (1.0f64 + 1e-4).sqrt()).abs() < 1e-4, "{g}");
        assert!((f.gain_at(200.0, fs) - 1.0).abs() < 1e-3);
        // Primed on a constant: zero output from the first sample on.
        for _ in 0..10 {
            assert!(f.filter(&Vector3::new(3.0, -2.0, 1.0)).norm() < 1e-12);
        }
    }

    #[test]
    fn cutoff_above_nyquist_is_refused() {
        let err = Butterworth2::low_pass(600.0, 1000.0).expect_err("above Nyquist");
        assert!(err.to_string().contains("cutoff_hz"));
    }
}
