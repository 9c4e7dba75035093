//! The one trait every fulcrum estimator implements.

use crate::Measurement;
use nalgebra::{Matrix3, Point3};

/// A fulcrum estimator: fed one validated [`Measurement`] per control step, it keeps an estimate of
/// the fulcrum (incision point) in the world frame.
///
/// Implementations allocate only at construction: `update` is meant for a 1 kHz control loop.
pub trait FulcrumEstimator {
    /// Feeds one measurement. Measurements must come in non-decreasing time order; an estimator
    /// that depends on time rejects an older one and leaves its state untouched.
    fn update(&mut self, measurement: &Measurement) -> UpdateOutcome;

    /// The current fulcrum estimate in the world frame, or `None` before the estimator has one.
    fn fulcrum_world(&self) -> Option<Point3<f64>>;

    /// Forgets every measurement: back to the state right after construction.
    fn reset(&mut self);

    /// Covariance of the fulcrum estimate (world frame, m²), for estimators that keep one
    /// (default: none).
    fn fulcrum_covariance_world(&self) -> Option<Matrix3<f64>> {
        None
    }
}

impl<E: FulcrumEstimator + ?Sized> FulcrumEstimator for Box<E> {
    fn update(&mut self, measurement: &Measurement) -> UpdateOutcome {
        (**self).update(measurement)
    }
    fn fulcrum_world(&self) -> Option<Point3<f64>> {
        (**self).fulcrum_world()
    }
    fn reset(&mut self) {
        (**self).reset()
    }
    fn fulcrum_covariance_world(&self) -> Option<Matrix3<f64>> {
        (**self).fulcrum_covariance_world()
    }
}

/// What one call of [`FulcrumEstimator::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum UpdateOutcome {
    /// The measurement was used.
    Updated,
    /// The measurement was valid but brought nothing new (for example, Dong's method when the
    /// instrument has not moved enough since the last stored axis); the estimate is unchanged.
    Unchanged,
    /// The measurement was refused; the state is exactly as before the call.
    Rejected(Rejection),
}

/// Why an estimator refused a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Rejection {
    /// The measurement is older than the last one used.
    OutOfOrder,
    /// The predicted instrument direction is degenerate (the fulcrum estimate sits on the wrist,
    /// or on the pole of a fixed angle frame).
    DegenerateGeometry,
    /// The innovation covariance could not be factorised.
    SingularInnovation,
    /// The innovation was larger than the configured gate allows.
    OutlierGate,
    /// The axes in the buffer do not determine a point (too parallel).
    IllConditioned,
    /// The axes in the buffer do not meet closely enough.
    ResidualTooLarge,
}

impl UpdateOutcome {
    /// `true` when the measurement was refused.
    pub fn is_rejected(&self) -> bool {
        matches!(self, Self::Rejected(_))
    }
}
