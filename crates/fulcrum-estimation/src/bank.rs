//! Several estimators fed the same stream: the set of fulcrum and tip estimates a controller or an
//! experiment runs side by side.

use crate::error::{ParamError, positive};
use crate::filter::FilteredDirection;
use crate::tip::{tip_along, tip_through_fulcrum};
use crate::{
    FulcrumEstimator, FulcrumRefinement, InvalidSample, Measurement, Sample, UpdateOutcome,
};
use nalgebra::Point3;

/// Label of the tip along the raw measured direction.
pub const RAW_TIP: &str = "raw";
/// Label of the tip along the low-pass filtered direction.
pub const FILTERED_TIP: &str = "filtered";
/// Suffix of the label of a refined fulcrum output.
pub const REFINED_SUFFIX: &str = "+refined";

/// One named fulcrum estimate and the tip through it, as of the last update.
#[derive(Debug, Clone, PartialEq)]
pub struct FulcrumOutput {
    /// Label, unique in the bank (`ekf`, `dong20+refined`, …).
    pub label: String,
    /// The fulcrum estimate, world frame, m.
    pub fulcrum_world: Option<Point3<f64>>,
    /// The tip through it (eq. 12), world frame, m.
    pub tip_world: Option<Point3<f64>>,
    /// Measurements this estimate's estimator refused so far.
    pub rejected: u64,
    /// RMS standard deviation of the fulcrum estimate over the three axes, `√(tr P_f / 3)`, m,
    /// for estimators that keep a covariance (the EKF; not its refined output).
    pub fulcrum_std: Option<f64>,
}

struct Slot {
    estimator: Box<dyn FulcrumEstimator + Send>,
    output: usize,
    refinement: Option<(FulcrumRefinement, usize)>,
}

/// Counts of what the bank was fed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BankStats {
    /// Valid measurements fed to every estimator.
    pub accepted: u64,
    /// Samples skipped for any reason (the sum of the counts below).
    pub invalid: u64,
    /// Of those: a field missing, NaN or infinite.
    pub non_finite: u64,
    /// Finite but out of range (time beyond ±1e12 s, a position beyond ±1000 m).
    pub out_of_range: u64,
    /// A direction of (almost) zero length.
    pub zero_direction: u64,
    /// Earlier than the last accepted sample.
    pub time_backwards: u64,
}

impl BankStats {
    fn count(&mut self, e: &InvalidSample) {
        self.invalid += 1;
        match e {
            InvalidSample::NonFiniteTime { .. }
            | InvalidSample::NonFinitePosition { .. }
            | InvalidSample::NonFiniteDirection { .. } => self.non_finite += 1,
            InvalidSample::ZeroDirection { .. } => self.zero_direction += 1,
            InvalidSample::TimeBackwards { .. } => self.time_backwards += 1,
            _ => self.out_of_range += 1,
        }
    }
}

/// Fulcrum estimators (each optionally refined) plus the raw and filtered direction tips, fed one
/// [`Sample`] at a time. A sample that fails validation is counted and skipped; every estimate
/// then holds its previous value.
pub struct EstimatorBank {
    slots: Vec<Slot>,
    outputs: Vec<FulcrumOutput>,
    direction_filter: FilteredDirection,
    instrument_length: f64,
    raw_tip: Option<Point3<f64>>,
    filtered_tip: Option<Point3<f64>>,
    stats: BankStats,
    last_t: Option<f64>,
}

/// Errors building a bank.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BankError {
    /// Two outputs would share a label.
    #[error("estimator label `{label}` is used twice")]
    DuplicateLabel {
        /// The label.
        label: String,
    },
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
}

impl EstimatorBank {
    /// An empty bank for an instrument of `instrument_length` m, with the direction filter used
    /// for the filtered tip.
    pub fn new(
        instrument_length: f64,
        direction_filter: FilteredDirection,
    ) -> Result<Self, BankError> {
        positive("instrument_length", instrument_length)?;
        Ok(Self {
            slots: Vec::new(),
            outputs: Vec::new(),
            direction_filter,
            instrument_length,
            raw_tip: None,
            filtered_tip: None,
            stats: BankStats::default(),
            last_t: None,
        })
    }

    /// Adds a fulcrum estimator under `label`; with `refine_gain`, also its refined output under
    /// `label+refined`.
    pub fn add(
        &mut self,
        label: impl Into<String>,
        estimator: Box<dyn FulcrumEstimator + Send>,
        refine_gain: Option<f64>,
    ) -> Result<(), BankError> {
        let label = label.into();
        let refined_label = format!("{label}{REFINED_SUFFIX}");
        for l in [&label, &refined_label] {
            if l == RAW_TIP || l == FILTERED_TIP || self.outputs.iter().any(|o| &o.label == l) {
                return Err(BankError::DuplicateLabel { label: l.clone() });
            }
        }
        let refinement = refine_gain.map(FulcrumRefinement::new).transpose()?;
        let output = self.push_output(label);
        let refinement = refinement.map(|r| (r, self.push_output(refined_label)));
        self.slots.push(Slot {
            estimator,
            output,
            refinement,
        });
        Ok(())
    }

    fn push_output(&mut self, label: String) -> usize {
        self.outputs.push(FulcrumOutput {
            label,
            fulcrum_world: None,
            tip_world: None,
            rejected: 0,
            fulcrum_std: None,
        });
        self.outputs.len() - 1
    }

    /// Feeds one sample to everything in the bank. Returns the validated measurement, or why the
    /// sample was skipped (counted in [`EstimatorBank::stats`] by reason; every estimate then
    /// holds its previous value). A sample earlier than the last accepted one is skipped too:
    /// the estimators, the direction filter and the tips all assume time goes forward.
    pub fn update(&mut self, sample: &Sample) -> Result<Measurement, InvalidSample> {
        let checked = Measurement::try_from_sample(sample).and_then(|m| match self.last_t {
            Some(previous) if m.t() < previous => {
                Err(InvalidSample::TimeBackwards { t: m.t(), previous })
            }
            _ => Ok(m),
        });
        let m = match checked {
            Ok(m) => m,
            Err(e) => {
                self.stats.count(&e);
                return Err(e);
            }
        };
        self.update_measurement(&m);
        Ok(m)
    }

    /// Feeds one already validated measurement.
    pub fn update_measurement(&mut self, m: &Measurement) {
        self.stats.accepted += 1;
        self.last_t = Some(self.last_t.map_or(m.t(), |t| t.max(m.t())));
        let l = self.instrument_length;
        for slot in &mut self.slots {
            let outcome = slot.estimator.update(m);
            let f = slot.estimator.fulcrum_world();
            let out = &mut self.outputs[slot.output];
            if let UpdateOutcome::Rejected(_) = outcome {
                out.rejected += 1;
            }
            out.fulcrum_world = f;
            out.fulcrum_std = slot
                .estimator
                .fulcrum_covariance_world()
                .map(|c| (c.trace() / 3.0).max(0.0).sqrt());
            out.tip_world = f.and_then(|f| tip_through_fulcrum(m.p_world(), &f, l));
            if let (Some((refinement, idx)), Some(f)) = (&mut slot.refinement, f) {
                let fr = refinement.update(&f, m);
                let out = &mut self.outputs[*idx];
                out.fulcrum_world = Some(fr);
                out.tip_world = tip_through_fulcrum(m.p_world(), &fr, l);
            }
        }
        self.raw_tip = Some(tip_along(m.p_world(), m.dir_world(), l));
        self.filtered_tip = self
            .direction_filter
            .update(m)
            .map(|d| tip_along(m.p_world(), &d, l));
    }

    /// Every fulcrum output, in the order added (a refined output right after its estimator's).
    pub fn outputs(&self) -> &[FulcrumOutput] {
        &self.outputs
    }

    /// The output with this label.
    pub fn output(&self, label: &str) -> Option<&FulcrumOutput> {
        self.outputs.iter().find(|o| o.label == label)
    }

    /// Labels of the fulcrum outputs, in [`EstimatorBank::outputs`] order.
    pub fn fulcrum_labels(&self) -> impl Iterator<Item = &str> {
        self.outputs.iter().map(|o| o.label.as_str())
    }

    /// Labels of every tip estimate: `raw`, `filtered`, then one per fulcrum output.
    pub fn tip_labels(&self) -> impl Iterator<Item = &str> {
        [RAW_TIP, FILTERED_TIP]
            .into_iter()
            .chain(self.fulcrum_labels())
    }

    /// Resolves a tip label to a [`TipSelector`] for the fast path [`EstimatorBank::tip`].
    pub fn tip_selector(&self, label: &str) -> Option<TipSelector> {
        match label {
            RAW_TIP => Some(TipSelector::Raw),
            FILTERED_TIP => Some(TipSelector::Filtered),
            _ => self
                .outputs
                .iter()
                .position(|o| o.label == label)
                .map(TipSelector::Output),
        }
    }

    /// The selected tip estimate.
    pub fn tip(&self, selector: TipSelector) -> Option<Point3<f64>> {
        match selector {
            TipSelector::Raw => self.raw_tip,
            TipSelector::Filtered => self.filtered_tip,
            TipSelector::Output(i) => self.outputs.get(i).and_then(|o| o.tip_world),
        }
    }

    /// Every tip estimate with its label, in [`EstimatorBank::tip_labels`] order.
    pub fn tips(&self) -> impl Iterator<Item = (&str, Option<Point3<f64>>)> {
        [(RAW_TIP, self.raw_tip), (FILTERED_TIP, self.filtered_tip)]
            .into_iter()
            .chain(self.outputs.iter().map(|o| (o.label.as_str(), o.tip_world)))
    }

    /// What the bank was fed.
    pub fn stats(&self) -> BankStats {
        self.stats
    }

    /// Instrument length used for the tips, m.
    pub fn instrument_length(&self) -> f64 {
        self.instrument_length
    }

    /// Resets every estimator, filter and counter.
    pub fn reset(&mut self) {
        for slot in &mut self.slots {
            slot.estimator.reset();
            if let Some((r, _)) = &mut slot.refinement {
                r.reset();
            }
        }
        for o in &mut self.outputs {
            o.fulcrum_world = None;
            o.tip_world = None;
            o.rejected = 0;
            o.fulcrum_std = None;
        }
        self.direction_filter.reset();
        self.raw_tip = None;
        self.filtered_tip = None;
        self.stats = BankStats::default();
        self.last_t = None;
    }
}

impl std::fmt::Debug for EstimatorBank {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EstimatorBank")
            .field("outputs", &self.outputs)
            .field("instrument_length", &self.instrument_length)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// Which tip estimate a controller reads, resolved once from a label.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TipSelector {
    /// Along the raw measured direction.
    Raw,
    /// Along the filtered direction.
    Filtered,
    /// Through the fulcrum output at this index.
    Output(usize),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DongLeastSquares, DongParams, EkfParams, FulcrumEkf};
    use nalgebra::Vector3;

    fn bank() -> EstimatorBank {
        let mut bank =
            EstimatorBank::new(0.4, FilteredDirection::new(10.0, 1000.0).expect("ok")).expect("ok");
        bank.add(
            "ekf",
            Box::new(FulcrumEkf::new(EkfParams::default()).expect("ok")),
            Some(0.01),
        )
        .expect("ok");
        bank.add(
            "dong20",
            Box::new(DongLeastSquares::new(DongParams::default()).expect("ok")),
            Some(0.01),
        )
        .expect("ok");
        bank
    }

    #[test]
    fn nan_samples_are_skipped_and_counted_and_poison_nothing() {
        let mut bank = bank();
        let f = Point3::new(0.0, 0.0, 0.0);
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let phase = std::f64::consts::PI * t;
            let p = Point3::new(0.075 * phase.cos(), 0.075 * phase.sin(), 0.25);
            let mut s = Sample {
                t,
                p_world: p.coords,
                dir_world: f - p,
            };
            match k % 7 {
                0 => s.dir_world.x = f64::NAN,
                1 => s.p_world.z = f64::INFINITY,
                2 => s = Sample::missing(t),
                _ => {}
            }
            let _ = bank.update(&s);
        }
        let stats = bank.stats();
        assert_eq!(
            stats.invalid,
            (0..3000).filter(|k| k % 7 < 3).count() as u64
        );
        assert_eq!(stats.accepted + stats.invalid, 3000);
        for o in bank.outputs() {
            let est = o.fulcrum_world.expect("estimate");
            assert!(
                (est - f).norm() < 1e-3,
                "{} off by {}",
                o.label,
                (est - f).norm()
            );
        }
        assert_eq!(
            bank.tip_labels().collect::<Vec<_>>(),
            [
                "raw",
                "filtered",
                "ekf",
                "ekf+refined",
                "dong20",
                "dong20+refined"
            ]
        );
        for (label, tip) in bank.tips() {
            assert!(tip.expect(label).coords.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn extreme_and_disordered_samples_are_counted_by_reason_and_poison_nothing() {
        let mut bank = bank();
        let f = Point3::new(0.0, 0.0, 0.0);
        let mut expected = BankStats::default();
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let phase = std::f64::consts::PI * t;
            let p = Point3::new(0.075 * phase.cos(), 0.075 * phase.sin(), 0.25);
            let mut s = Sample {
                t,
                p_world: p.coords,
                dir_world: f - p,
            };
            match k % 11 {
                0 if k > 0 => {
                    s.t -= 0.5;
                    expected.time_backwards += 1;
                }
                1 => {
                    s.p_world.y = 1e300;
                    expected.out_of_range += 1;
                }
                2 => {
                    s.t = 1e300;
                    expected.out_of_range += 1;
                }
                3 => {
                    s.dir_world = Vector3::new(1e-320, 0.0, 0.0);
                    expected.zero_direction += 1;
                }
                // Finite components whose squares overflow: a valid direction.
                4 => s.dir_world *= 1e307,
                5 => {
                    s.dir_world.z = f64::NEG_INFINITY;
                    expected.non_finite += 1;
                }
                _ => {}
            }
            let _ = bank.update(&s);
        }
        let stats = bank.stats();
        expected.invalid = expected.non_finite
            + expected.out_of_range
            + expected.zero_direction
            + expected.time_backwards;
        expected.accepted = 3000 - expected.invalid;
        assert_eq!(stats, expected);
        for o in bank.outputs() {
            let est = o.fulcrum_world.expect("estimate");
            assert!(
                (est - f).norm() < 1e-3,
                "{} off by {}",
                o.label,
                (est - f).norm()
            );
            assert_eq!(o.rejected, 0, "{}", o.label);
        }
    }

    #[test]
    fn duplicate_labels_are_refused() {
        let mut bank = bank();
        let err = bank
            .add(
                "ekf",
                Box::new(FulcrumEkf::new(EkfParams::default()).expect("ok")),
                None,
            )
            .expect_err("duplicate");
        assert!(err.to_string().contains("`ekf`"));
        let _ = Vector3::<f64>::zeros();
    }
}
