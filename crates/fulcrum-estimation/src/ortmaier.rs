//! Ortmaier & Hirzinger's pairwise fulcrum: the closest point of consecutive axis pairs, averaged.

use crate::axis::{Axis, MotionGate};
use crate::error::{ParamError, at_least, positive};
use crate::{FulcrumEstimator, Measurement, Rejection, UpdateOutcome};
use nalgebra::{Point3, Vector3};

/// Parameters of [`OrtmaierPairwise`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrtmaierParams {
    /// Number of pair points averaged (a moving window, so the estimate can follow a moving
    /// fulcrum), ≥ 1 (default: 20).
    pub window: usize,
    /// When a new axis is taken (default: 5 mm or acos 0.99).
    pub gate: MotionGate,
    /// Smallest angle between the two axes of a pair, rad: closer to parallel and the pair is
    /// skipped (default: 0.5°).
    pub min_pair_angle: f64,
}

impl Default for OrtmaierParams {
    fn default() -> Self {
        Self {
            window: 20,
            gate: MotionGate::default(),
            min_pair_angle: 0.5f64.to_radians(),
        }
    }
}

impl OrtmaierParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamError> {
        at_least("window", self.window, 1)?;
        self.gate.validate()?;
        positive("min_pair_angle", self.min_pair_angle)
    }
}

/// Average of the closest points of consecutive axis pairs (Ortmaier & Hirzinger, IROS 2000),
/// over a moving window kept as a running sum.
#[derive(Debug, Clone)]
pub struct OrtmaierPairwise {
    params: OrtmaierParams,
    points: Vec<Point3<f64>>,
    head: usize,
    sum: Vector3<f64>,
    last: Option<Axis>,
    last_t: f64,
}

impl OrtmaierPairwise {
    /// An estimator with an empty window.
    pub fn new(params: OrtmaierParams) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            params,
            points: Vec::with_capacity(params.window),
            head: 0,
            sum: Vector3::zeros(),
            last: None,
            last_t: f64::NEG_INFINITY,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &OrtmaierParams {
        &self.params
    }

    /// Number of pair points in the window.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// `true` before the first pair point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

impl FulcrumEstimator for OrtmaierPairwise {
    fn update(&mut self, m: &Measurement) -> UpdateOutcome {
        if m.t() < self.last_t {
            return UpdateOutcome::Rejected(Rejection::OutOfOrder);
        }
        self.last_t = m.t();
        let axis = Axis::from(m);
        let Some(last) = self.last else {
            self.last = Some(axis);
            return UpdateOutcome::Unchanged;
        };
        if !self.params.gate.has_moved(&last, &axis) {
            return UpdateOutcome::Unchanged;
        }
        self.last = Some(axis);
        let Some(point) = last.closest_point_between(&axis, self.params.min_pair_angle.sin())
        else {
            return UpdateOutcome::Rejected(Rejection::IllConditioned);
        };
        if self.points.len() < self.params.window {
            self.points.push(point);
        } else {
            let old = std::mem::replace(&mut self.points[self.head], point);
            self.sum -= old.coords;
            self.head = (self.head + 1) % self.params.window;
        }
        self.sum += point.coords;
        UpdateOutcome::Updated
    }

    fn fulcrum_world(&self) -> Option<Point3<f64>> {
        (!self.points.is_empty()).then(|| Point3::from(self.sum / self.points.len() as f64))
    }

    fn reset(&mut self) {
        self.points.clear();
        self.head = 0;
        self.sum = Vector3::zeros();
        self.last = None;
        self.last_t = f64::NEG_INFINITY;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noiseless_pivoting_recovers_the_fulcrum() {
        let f = Point3::new(0.01, 0.02, -0.01);
        let mut est = OrtmaierPairwise::new(OrtmaierParams::default()).expect("valid");
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let phase = std::f64::consts::PI * t;
            let p = Point3::new(0.075 * phase.cos(), 0.075 * phase.sin(), 0.25);
            est.update(&Measurement::new(t, p, f - p).expect("valid"));
        }
        assert!(est.len() > 10);
        assert!((est.fulcrum_world().expect("estimate") - f).norm() < 1e-9);
    }
}
