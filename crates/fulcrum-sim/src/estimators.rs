//! The estimator configuration (TOML), shared by `fulcrum estimate`, the experiments' sidecar
//! files and scenes, and its translation into an [`EstimatorBank`].
//!
//! Angles are in degrees here, at the user-facing edge, and named so (`*_deg`); everything else
//! is SI. Every field has a default, so an empty table is a valid configuration.

use fulcrum_estimation::{
    AngleFrame, BankError, CovarianceUpdate, DEFAULT_ANGLE_STD_DEG, DEFAULT_INITIAL_FULCRUM_DEPTH,
    DEFAULT_MAX_DEVIATION_DEG, DongLeastSquares, DongParams, EkfParams, EstimatorBank,
    FilteredDirection, FulcrumEkf, FulcrumRefinement, InitialFulcrum, MotionGate, OrtmaierPairwise,
    OrtmaierParams, ParamError,
};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// Which estimators run, and with what parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorsConfig {
    /// Instrument length l used for the tip estimates, m (default: 0.4). In a scene the
    /// robot's `robot.instrument_length` is the one the tips use: leave this out there (a
    /// different value is an error naming both fields).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub instrument_length: Option<f64>,
    /// Sample rate of the stream, Hz, used by the direction filter (default: 1000). In a scene
    /// the stream is sampled every step: the rate is `1/dt`; leave this out there (a different
    /// value is an error naming both fields).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_rate_hz: Option<f64>,
    /// Cut-off of the filtered-direction tip, Hz (default: 10).
    pub filter_cutoff_hz: f64,
    /// Correction gain γ of the refinement, per sample (default: 0.01).
    pub refine_gain: f64,
    /// The EKF, if it runs (default: one EKF, refined).
    pub ekf: Option<EkfConfig>,
    /// Dong estimators, one per buffer size (default: n = 20, refined).
    pub dong: Vec<DongConfig>,
    /// Ortmaier estimators (default: none).
    pub ortmaier: Vec<OrtmaierConfig>,
}

/// The sample rate of a stream that does not say its own, Hz (the paper's 1 kHz).
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 1000.0;

impl Default for EstimatorsConfig {
    fn default() -> Self {
        Self {
            instrument_length: None,
            sample_rate_hz: None,
            filter_cutoff_hz: FilteredDirection::PAPER_CUTOFF_HZ,
            refine_gain: FulcrumRefinement::DEFAULT_GAIN,
            ekf: Some(EkfConfig::default()),
            dong: vec![DongConfig::default()],
            ortmaier: Vec::new(),
        }
    }
}

/// Angle frame of the EKF.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrameChoice {
    /// Re-centred on the measured direction (singularity-free).
    Recentring,
    /// Eq. 7 in the world frame, as printed.
    World,
}

/// Covariance update form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CovarianceChoice {
    /// Joseph form.
    Joseph,
    /// `(I − KH) P`.
    Standard,
}

/// The EKF's parameters as written in TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EkfConfig {
    /// Output label (default: "ekf").
    pub label: String,
    /// Also report the refined estimate (default: true).
    pub refine: bool,
    /// Random-walk intensity of the wrist, m/√s (default: 0.05).
    pub wrist_process_std: f64,
    /// Random-walk intensity of the fulcrum, m/√s (default: 1e-4).
    pub fulcrum_process_std: f64,
    /// Wrist position measurement noise, m (default: 1e-5).
    pub wrist_measurement_std: f64,
    /// Altitude measurement noise σα, degrees (default: 0.2).
    pub angle_measurement_std_deg: f64,
    /// Initial fulcrum: this far along the first axis, m (default: 0.15), unless
    /// `initial_fulcrum` is given.
    pub initial_fulcrum_depth: f64,
    /// Initial fulcrum position, world frame, m (default: none).
    pub initial_fulcrum: Option<[f64; 3]>,
    /// Initial fulcrum standard deviation per axis, m (default: 0.1).
    pub initial_fulcrum_std: f64,
    /// Initial wrist standard deviation per axis, m (default: 1e-3).
    pub initial_wrist_std: f64,
    /// Angle frame (default: recentring).
    pub frame: FrameChoice,
    /// Largest deviation from the recentring frame's axis, degrees (default: 60).
    pub frame_max_deviation_deg: f64,
    /// Covariance update form (default: joseph).
    pub covariance_update: CovarianceChoice,
    /// χ² gate on the normalised innovation (default: none).
    pub nis_gate: Option<f64>,
}

impl Default for EkfConfig {
    fn default() -> Self {
        let p = EkfParams::default();
        Self {
            label: "ekf".into(),
            refine: true,
            wrist_process_std: p.wrist_process_std,
            fulcrum_process_std: p.fulcrum_process_std,
            wrist_measurement_std: p.wrist_measurement_std,
            angle_measurement_std_deg: DEFAULT_ANGLE_STD_DEG,
            initial_fulcrum_depth: DEFAULT_INITIAL_FULCRUM_DEPTH,
            initial_fulcrum: None,
            initial_fulcrum_std: p.initial_fulcrum_std,
            initial_wrist_std: p.initial_wrist_std,
            frame: FrameChoice::Recentring,
            frame_max_deviation_deg: DEFAULT_MAX_DEVIATION_DEG,
            covariance_update: CovarianceChoice::Joseph,
            nis_gate: None,
        }
    }
}

impl EkfConfig {
    /// The filter; an error names the table's key, in its units (degrees for angles).
    pub fn build(&self) -> Result<FulcrumEkf, ParamError> {
        FulcrumEkf::new(self.params()).map_err(in_config_words)
    }

    /// The estimation crate's parameters (degrees converted to radians).
    pub fn params(&self) -> EkfParams {
        EkfParams {
            wrist_process_std: self.wrist_process_std,
            fulcrum_process_std: self.fulcrum_process_std,
            wrist_measurement_std: self.wrist_measurement_std,
            angle_measurement_std: self.angle_measurement_std_deg.to_radians(),
            initial_fulcrum: match self.initial_fulcrum {
                Some(p) => InitialFulcrum::At(Point3::from(p)),
                None => InitialFulcrum::AlongFirstAxis {
                    depth: self.initial_fulcrum_depth,
                },
            },
            initial_fulcrum_std: self.initial_fulcrum_std,
            initial_wrist_std: self.initial_wrist_std,
            frame: match self.frame {
                FrameChoice::World => AngleFrame::World,
                FrameChoice::Recentring => AngleFrame::Recentring {
                    max_deviation: self.frame_max_deviation_deg.to_radians(),
                },
            },
            covariance_update: match self.covariance_update {
                CovarianceChoice::Joseph => CovarianceUpdate::Joseph,
                CovarianceChoice::Standard => CovarianceUpdate::Standard,
            },
            nis_gate: self.nis_gate,
        }
    }
}

/// Motion gate as written in TOML.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GateConfig {
    /// Wrist displacement that admits a new axis, m (default: 0.005).
    pub min_translation: f64,
    /// Direction change that admits a new axis, degrees (default: acos 0.99 ≈ 8.11).
    pub min_rotation_deg: f64,
}

impl Default for GateConfig {
    fn default() -> Self {
        let g = MotionGate::default();
        Self {
            min_translation: g.min_translation,
            min_rotation_deg: g.min_rotation.to_degrees(),
        }
    }
}

impl GateConfig {
    fn gate(&self) -> MotionGate {
        MotionGate {
            min_translation: self.min_translation,
            min_rotation: self.min_rotation_deg.to_radians(),
        }
    }
}

/// Dong's estimator as written in TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DongConfig {
    /// Output label (default: `dong<n>`, e.g. `dong20`).
    pub label: Option<String>,
    /// Also report the refined estimate (default: true).
    pub refine: bool,
    /// Buffer size n (default: 20).
    pub buffer_len: usize,
    /// Motion gate.
    #[serde(flatten)]
    pub gate: GateConfig,
    /// Smallest λmin/λmax accepted (default: 1e-4).
    pub min_conditioning: f64,
    /// Largest RMS residual accepted, m (default: none).
    pub max_rms_residual: Option<f64>,
}

impl Default for DongConfig {
    fn default() -> Self {
        let p = DongParams::default();
        Self {
            label: None,
            refine: true,
            buffer_len: p.buffer_len,
            gate: GateConfig::default(),
            min_conditioning: p.min_conditioning,
            max_rms_residual: p.max_rms_residual,
        }
    }
}

impl DongConfig {
    /// The estimator; an error names the table's key, in its units (degrees for angles).
    pub fn build(&self) -> Result<DongLeastSquares, ParamError> {
        DongLeastSquares::new(self.params()).map_err(in_config_words)
    }

    /// A refined Dong estimator with buffer size n and default thresholds.
    pub fn with_buffer(buffer_len: usize) -> Self {
        Self {
            buffer_len,
            ..Self::default()
        }
    }

    /// The output label.
    pub fn label(&self) -> String {
        self.label
            .clone()
            .unwrap_or_else(|| format!("dong{}", self.buffer_len))
    }

    /// The estimation crate's parameters.
    pub fn params(&self) -> DongParams {
        DongParams {
            buffer_len: self.buffer_len,
            gate: self.gate.gate(),
            min_conditioning: self.min_conditioning,
            max_rms_residual: self.max_rms_residual,
        }
    }
}

/// Ortmaier's estimator as written in TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OrtmaierConfig {
    /// Output label (default: "ortmaier").
    pub label: String,
    /// Also report the refined estimate (default: false).
    pub refine: bool,
    /// Pair points averaged (default: 20).
    pub window: usize,
    /// Motion gate.
    #[serde(flatten)]
    pub gate: GateConfig,
    /// Smallest angle between the two axes of a pair, degrees (default: 0.5).
    pub min_pair_angle_deg: f64,
}

impl Default for OrtmaierConfig {
    fn default() -> Self {
        let p = OrtmaierParams::default();
        Self {
            label: "ortmaier".into(),
            refine: false,
            window: p.window,
            gate: GateConfig::default(),
            min_pair_angle_deg: p.min_pair_angle.to_degrees(),
        }
    }
}

impl OrtmaierConfig {
    /// The estimation crate's parameters.
    pub fn params(&self) -> OrtmaierParams {
        OrtmaierParams {
            window: self.window,
            gate: self.gate.gate(),
            min_pair_angle: self.min_pair_angle_deg.to_radians(),
        }
    }
}

/// A configuration that could not be turned into estimators: `section` says which table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[{section}]")]
pub struct EstimatorConfigError {
    /// The table (`ekf`, `dong[1]`, `ortmaier[0]`, or the top level).
    pub section: String,
    /// What is wrong.
    #[source]
    pub source: BankError,
}

/// A parameter error in the configuration's own words: an angle by the key written in the table
/// (`angle_measurement_std_deg`), in degrees, not the estimator's radians.
fn in_config_words(e: ParamError) -> ParamError {
    const ANGLES: &[(&str, &str)] = &[
        ("angle_measurement_std", "angle_measurement_std_deg"),
        ("frame.max_deviation", "frame_max_deviation_deg"),
        ("gate.min_rotation", "gate.min_rotation_deg"),
        ("min_pair_angle", "min_pair_angle_deg"),
    ];
    match e {
        ParamError::OutOfRange {
            field,
            value,
            requirement,
        } => match ANGLES.iter().find(|(internal, _)| *internal == field) {
            Some((_, key)) => ParamError::OutOfRange {
                field: key,
                value: value.to_degrees(),
                requirement: match requirement {
                    "in (0, π/2) rad" => "in (0, 90)°",
                    other => other,
                },
            },
            None => e,
        },
        other => other,
    }
}

/// Instrument length of a configuration that gives none, m: the paper's 40 cm instrument.
pub const DEFAULT_INSTRUMENT_LENGTH: f64 = 0.4;

impl EstimatorsConfig {
    /// The instrument length the tips use, m.
    pub fn instrument_length(&self) -> f64 {
        self.instrument_length.unwrap_or(DEFAULT_INSTRUMENT_LENGTH)
    }

    /// Builds the bank: the EKF first, then the Dong and Ortmaier estimators in file order.
    pub fn build(&self) -> Result<EstimatorBank, EstimatorConfigError> {
        self.build_for_length(self.instrument_length())
    }

    /// This configuration for a stream sampled every `dt` s: `sample_rate_hz` is `1/dt` unless
    /// it says its own (what a run writes beside its trace, for `fulcrum estimate`).
    pub fn sampled_every(mut self, dt: f64) -> Self {
        self.sample_rate_hz.get_or_insert(1.0 / dt);
        self
    }

    /// The sample rate of a stream sampled every `dt` s, `1/dt`; `Err` with the value and its
    /// words when `sample_rate_hz` gives another (the estimators get one sample a step: a rate
    /// written for a 1 kHz stream would filter another as if at 1 kHz).
    pub fn rate_for_step(&self, dt: f64) -> Result<f64, (String, &'static str)> {
        let rate = 1.0 / dt;
        match self.sample_rate_hz {
            Some(r) if (r - rate).abs() > 1e-9 * rate => Err((
                format!(
                    "{} Hz (1/dt = {} Hz)",
                    crate::range::number_text(r),
                    crate::range::number_text(rate)
                ),
                "left out, or equal to 1/dt: the estimators get one sample a step",
            )),
            _ => Ok(rate),
        }
    }

    /// The stream's sample rate, Hz: `sample_rate_hz`, by default 1000.
    pub fn sample_rate(&self) -> f64 {
        self.sample_rate_hz.unwrap_or(DEFAULT_SAMPLE_RATE_HZ)
    }

    /// [`EstimatorsConfig::build`] for an instrument of `instrument_length` m (a scene's robot).
    pub fn build_for_length(
        &self,
        instrument_length: f64,
    ) -> Result<EstimatorBank, EstimatorConfigError> {
        self.build_for(instrument_length, self.sample_rate())
    }

    /// [`EstimatorsConfig::build`] for an instrument of `instrument_length` m and a stream at
    /// `sample_rate_hz` (a scene's: `1/dt`).
    pub fn build_for(
        &self,
        instrument_length: f64,
        sample_rate_hz: f64,
    ) -> Result<EstimatorBank, EstimatorConfigError> {
        let top = |source: BankError| EstimatorConfigError {
            section: "estimators".into(),
            source,
        };
        let filter = FilteredDirection::new(self.filter_cutoff_hz, sample_rate_hz)
            .map_err(|e| top(e.into()))?;
        let mut bank = EstimatorBank::new(instrument_length, filter).map_err(top)?;
        let gain = |refine: bool| refine.then_some(self.refine_gain);
        let wrap = |section: String| {
            move |e: ParamError| EstimatorConfigError {
                section,
                source: in_config_words(e).into(),
            }
        };
        if let Some(ekf) = &self.ekf {
            let est = ekf.build().map_err(wrap("ekf".into()))?;
            bank.add(ekf.label.clone(), Box::new(est), gain(ekf.refine))
                .map_err(|source| EstimatorConfigError {
                    section: "ekf".into(),
                    source,
                })?;
        }
        for (k, d) in self.dong.iter().enumerate() {
            let section = format!("dong[{k}]");
            let est = d.build().map_err(wrap(section.clone()))?;
            bank.add(d.label(), Box::new(est), gain(d.refine))
                .map_err(|source| EstimatorConfigError { section, source })?;
        }
        for (k, o) in self.ortmaier.iter().enumerate() {
            let section = format!("ortmaier[{k}]");
            let est = OrtmaierPairwise::new(o.params()).map_err(wrap(section.clone()))?;
            bank.add(o.label.clone(), Box::new(est), gain(o.refine))
                .map_err(|source| EstimatorConfigError { section, source })?;
        }
        Ok(bank)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_toml_is_the_default() {
        let c: EstimatorsConfig = toml::from_str("").expect("parses");
        assert_eq!(c, EstimatorsConfig::default());
        let bank = c.build().expect("builds");
        let labels: Vec<_> = bank.tip_labels().collect();
        // The six tip estimators of Sec. V-D.
        assert_eq!(
            labels,
            [
                "raw",
                "filtered",
                "ekf",
                "ekf+refined",
                "dong20",
                "dong20+refined"
            ]
        );
    }

    #[test]
    fn round_trips_through_toml_exactly() {
        let c = EstimatorsConfig {
            dong: vec![DongConfig::with_buffer(10), DongConfig::with_buffer(100)],
            ortmaier: vec![OrtmaierConfig::default()],
            ..EstimatorsConfig::default()
        };
        let text = toml::to_string(&c).expect("serialises");
        let back: EstimatorsConfig = toml::from_str(&text).expect("parses");
        assert_eq!(back, c);
    }

    use crate::error_chain as chain;

    #[test]
    fn errors_name_the_table_and_field() {
        let c: EstimatorsConfig = toml::from_str("[[dong]]\nbuffer_len = 1\n").expect("parses");
        let err = chain(&c.build().expect_err("n < 2"));
        assert!(
            err.contains("[dong[0]]") && err.contains("buffer_len = 1"),
            "{err}"
        );
        let c: EstimatorsConfig =
            toml::from_str("[ekf]\nangle_measurement_std_deg = -0.2\n").expect("parses");
        let err = chain(&c.build().expect_err("negative"));
        // Named as written, in degrees: not the estimator's radians.
        assert!(
            err.contains("[ekf]") && err.contains("angle_measurement_std_deg = -0.2"),
            "{err}"
        );
        let c: EstimatorsConfig =
            toml::from_str("[[ortmaier]]\nmin_pair_angle_deg = -3.0\n").expect("parses");
        let err = chain(&c.build().expect_err("negative"));
        assert!(err.contains("min_pair_angle_deg = -3"), "{err}");
        let err = toml::from_str::<EstimatorsConfig>("[ekf]\nbogus = 1\n")
            .expect_err("unknown key")
            .to_string();
        assert!(err.contains("bogus"), "{err}");
    }

    /// A stream sampled every step: left out, the rate is 1/dt (4 kHz for 0.25 ms); given, it
    /// must be that rate, else it is refused with both numbers (a 1 kHz file read for another dt).
    #[test]
    fn the_sample_rate_is_the_step_rate() {
        let mut c = EstimatorsConfig::default();
        assert_eq!(c.rate_for_step(0.00025), Ok(4000.0));
        assert_eq!(c.rate_for_step(0.001), Ok(1000.0));
        c.sample_rate_hz = Some(1000.0);
        assert_eq!(c.rate_for_step(0.001), Ok(1000.0));
        let (value, _) = c
            .rate_for_step(0.00025)
            .expect_err("1 kHz for a 4 kHz stream");
        assert!(
            value.contains("1000 Hz") && value.contains("4000 Hz"),
            "{value}"
        );
    }
}
