//! Dong & Morel's least-squares fulcrum: the best intersection of the last n instrument axes.

use crate::axis::{Axis, MotionGate, symmetric_eigenvalues};
use crate::error::{ParamError, at_least, positive};
use crate::{FulcrumEstimator, Measurement, Rejection, UpdateOutcome};
use nalgebra::{Matrix3, Point3, Vector3};

/// Parameters of [`DongLeastSquares`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DongParams {
    /// Number n of axes kept in the circular buffer, ≥ 2 (default: 20).
    pub buffer_len: usize,
    /// When a new axis enters the buffer (default: 5 mm or acos 0.99).
    pub gate: MotionGate,
    /// Smallest accepted ratio λmin/λmax of the normal matrix `Σ (I − u uᵀ)`: below it the axes
    /// are too parallel to locate a point and the estimate is held (default: 1e-4).
    pub min_conditioning: f64,
    /// If set, the solution is accepted only when the RMS distance from it to the buffered axes is
    /// below this, m (default: none).
    pub max_rms_residual: Option<f64>,
}

impl Default for DongParams {
    fn default() -> Self {
        Self {
            buffer_len: 20,
            gate: MotionGate::default(),
            min_conditioning: 1e-4,
            max_rms_residual: None,
        }
    }
}

impl DongParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamError> {
        at_least("buffer_len", self.buffer_len, 2)?;
        self.gate.validate()?;
        positive("min_conditioning", self.min_conditioning)?;
        if let Some(r) = self.max_rms_residual {
            positive("max_rms_residual", r)?;
        }
        Ok(())
    }
}

/// Least-squares intersection of the last n axes (Dong & Morel, ICRA 2016).
///
/// The normal equations `A x = b`, `A = Σ (I − uⱼuⱼᵀ)`, `b = Σ (I − uⱼuⱼᵀ) pⱼ` are kept as running
/// sums: a new axis is a rank-one add, the evicted one a rank-one remove, so an update costs the
/// same whatever n is.
#[derive(Debug, Clone)]
pub struct DongLeastSquares {
    params: DongParams,
    ring: Vec<Axis>,
    head: usize,
    a: Matrix3<f64>,
    b: Vector3<f64>,
    /// Σ pⱼᵀ (I − uⱼuⱼᵀ) pⱼ, for the residual.
    c: f64,
    last: Option<Axis>,
    last_t: f64,
    estimate: Option<Point3<f64>>,
    rms_residual: f64,
    stored: u64,
}

impl DongLeastSquares {
    /// An estimator with an empty buffer.
    pub fn new(params: DongParams) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            params,
            ring: Vec::with_capacity(params.buffer_len),
            head: 0,
            a: Matrix3::zeros(),
            b: Vector3::zeros(),
            c: 0.0,
            last: None,
            last_t: f64::NEG_INFINITY,
            estimate: None,
            rms_residual: f64::NAN,
            stored: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DongParams {
        &self.params
    }

    /// Number of axes in the buffer.
    pub fn len(&self) -> usize {
        self.ring.len()
    }

    /// `true` before the first axis.
    pub fn is_empty(&self) -> bool {
        self.ring.is_empty()
    }

    /// `true` once the buffer holds n axes.
    pub fn is_full(&self) -> bool {
        self.ring.len() == self.params.buffer_len
    }

    /// Axes stored since construction (including evicted ones).
    pub fn axes_stored(&self) -> u64 {
        self.stored
    }

    /// RMS distance from the last solution to the buffered axes, m (NaN before a solution).
    pub fn rms_residual(&self) -> f64 {
        self.rms_residual
    }

    fn accumulate(&mut self, axis: &Axis, sign: f64) {
        let proj = axis.normal_projector();
        let pp = proj * axis.p_world.coords;
        self.a += proj * sign;
        self.b += pp * sign;
        self.c += sign * axis.p_world.coords.dot(&pp);
    }

    /// Recomputes the running sums from the buffer (used by tests to bound drift).
    #[doc(hidden)]
    pub fn sums_from_scratch(&self) -> (Matrix3<f64>, Vector3<f64>) {
        let mut a = Matrix3::zeros();
        let mut b = Vector3::zeros();
        for axis in &self.ring {
            let proj = axis.normal_projector();
            a += proj;
            b += proj * axis.p_world.coords;
        }
        (a, b)
    }

    /// The running sums `(A, b)`.
    #[doc(hidden)]
    pub fn sums(&self) -> (Matrix3<f64>, Vector3<f64>) {
        (self.a, self.b)
    }

    fn solve(&mut self) -> UpdateOutcome {
        if self.ring.len() < 2 {
            return UpdateOutcome::Unchanged;
        }
        let [lmin, _, lmax] = symmetric_eigenvalues(&self.a);
        if !(lmin > self.params.min_conditioning * lmax) {
            return UpdateOutcome::Rejected(Rejection::IllConditioned);
        }
        let Some(chol) = self.a.cholesky() else {
            return UpdateOutcome::Rejected(Rejection::IllConditioned);
        };
        let x = chol.solve(&self.b);
        let n = self.ring.len() as f64;
        let ms = (x.dot(&(self.a * x)) - 2.0 * self.b.dot(&x) + self.c) / n;
        let rms = ms.max(0.0).sqrt();
        if let Some(max) = self.params.max_rms_residual
            && !(rms <= max)
        {
            return UpdateOutcome::Rejected(Rejection::ResidualTooLarge);
        }
        self.rms_residual = rms;
        self.estimate = Some(Point3::from(x));
        UpdateOutcome::Updated
    }
}

impl FulcrumEstimator for DongLeastSquares {
    fn update(&mut self, m: &Measurement) -> UpdateOutcome {
        if m.t() < self.last_t {
            return UpdateOutcome::Rejected(Rejection::OutOfOrder);
        }
        self.last_t = m.t();
        let axis = Axis::from(m);
        if let Some(last) = &self.last
            && !self.params.gate.has_moved(last, &axis)
        {
            return UpdateOutcome::Unchanged;
        }
        if self.ring.len() < self.params.buffer_len {
            self.ring.push(axis);
        } else {
            let old = std::mem::replace(&mut self.ring[self.head], axis);
            self.accumulate(&old, -1.0);
            self.head = (self.head + 1) % self.params.buffer_len;
        }
        self.accumulate(&axis, 1.0);
        self.last = Some(axis);
        self.stored += 1;
        self.solve()
    }

    fn fulcrum_world(&self) -> Option<Point3<f64>> {
        self.estimate
    }

    fn reset(&mut self) {
        self.ring.clear();
        self.head = 0;
        self.a = Matrix3::zeros();
        self.b = Vector3::zeros();
        self.c = 0.0;
        self.last = None;
        self.last_t = f64::NEG_INFINITY;
        self.estimate = None;
        self.rms_residual = f64::NAN;
        self.stored = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    #[test]
    fn three_perpendicular_lines_meet_at_their_point() {
        let f = Point3::new(0.1, -0.2, 0.3);
        let mut dong = DongLeastSquares::new(DongParams {
            buffer_len: 3,
            ..DongParams::default()
        })
        .expect("valid");
        for (k, d) in [Vector3::x(), Vector3::y(), Vector3::z()]
            .iter()
            .enumerate()
        {
            let p = f - d * 0.25;
            dong.update(&Measurement::new(k as f64, p, *d).expect("valid"));
        }
        let est = dong.fulcrum_world().expect("solved");
        assert!((est - f).norm() < 1e-12);
        assert!(dong.rms_residual() < 1e-9);
    }

    #[test]
    fn parallel_axes_are_ill_conditioned() {
        let mut dong = DongLeastSquares::new(DongParams::default()).expect("valid");
        let d = -Vector3::z();
        dong.update(&Measurement::new(0.0, Point3::new(0.0, 0.0, 0.2), d).expect("valid"));
        let out =
            dong.update(&Measurement::new(1.0, Point3::new(0.01, 0.0, 0.2), d).expect("valid"));
        assert_eq!(out, UpdateOutcome::Rejected(Rejection::IllConditioned));
        assert!(dong.fulcrum_world().is_none());
    }

    #[test]
    fn still_instrument_adds_nothing() {
        let mut dong = DongLeastSquares::new(DongParams::default()).expect("valid");
        let m = Measurement::new(0.0, Point3::new(0.0, 0.0, 0.2), -Vector3::z()).expect("valid");
        dong.update(&m);
        for k in 1..100 {
            let m = Measurement::new(k as f64 * 1e-3, *m.p_world(), m.dir_world().into_inner())
                .expect("valid");
            assert_eq!(dong.update(&m), UpdateOutcome::Unchanged);
        }
        assert_eq!(dong.len(), 1);
    }

    #[test]
    fn running_sums_do_not_drift() {
        let f = Point3::new(0.02, 0.01, -0.03);
        let mut dong = DongLeastSquares::new(DongParams {
            buffer_len: 10,
            ..DongParams::default()
        })
        .expect("valid");
        for k in 0..200_000 {
            let phase = k as f64 * 0.37;
            let p = Point3::new(
                0.3 * phase.cos(),
                0.3 * phase.sin(),
                0.25 + 0.01 * phase.sin(),
            );
            let d = Unit::new_normalize(f - p);
            dong.update(&Measurement::new(k as f64, p, d.into_inner()).expect("valid"));
        }
        let (a, b) = dong.sums();
        let (a0, b0) = dong.sums_from_scratch();
        // 200k rank-one adds and removes of O(1) terms: rounding grows like √N·ε ≈ 1e-13.
        assert!((a - a0).norm() < 1e-10 && (b - b0).norm() < 1e-10);
        assert!((dong.fulcrum_world().expect("solved") - f).norm() < 1e-9);
    }

    #[test]
    fn buffer_of_one_is_refused() {
        let err = DongLeastSquares::new(DongParams {
            buffer_len: 1,
            ..DongParams::default()
        })
        .expect_err("n < 2");
        assert!(err.to_string().contains("buffer_len = 1"), "{err}");
    }
}
