//! Fulcrum refinement (eqs. 9–11): pull any fulcrum estimate onto the measured instrument axis.

use crate::error::{ParamError, in_open_unit_interval};
use crate::{FulcrumEstimator, Measurement, UpdateOutcome};
use nalgebra::Point3;

/// The refinement filter on its own: `f_p = p + ((f − p)·i) i` (eq. 9), then
/// `f_r ← (1 − γ) f_r + γ f_p` (eq. 11). Use [`Refined`] to put it over an estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FulcrumRefinement {
    gain: f64,
    refined: Option<Point3<f64>>,
}

impl FulcrumRefinement {
    /// Default correction gain γ per sample (time constant ≈ 100 samples, 0.1 s at 1 kHz).
    pub const DEFAULT_GAIN: f64 = 0.01;

    /// A refinement with correction gain γ in (0, 1).
    pub fn new(gain: f64) -> Result<Self, ParamError> {
        in_open_unit_interval("refine_gain", gain)?;
        Ok(Self {
            gain,
            refined: None,
        })
    }

    /// The correction gain γ.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// Projection of `f` onto the measured axis (eq. 9).
    pub fn project(f: &Point3<f64>, m: &Measurement) -> Point3<f64> {
        let i = m.dir_world().into_inner();
        m.p_world() + i * (f - m.p_world()).dot(&i)
    }

    /// One step of eq. 10 with the fulcrum estimate `f`; the first call starts at the projection.
    pub fn update(&mut self, f: &Point3<f64>, m: &Measurement) -> Point3<f64> {
        let fp = Self::project(f, m);
        let fr = match self.refined {
            None => fp,
            Some(prev) => prev + (fp - prev) * self.gain,
        };
        self.refined = Some(fr);
        fr
    }

    /// The refined fulcrum `f_r`, once there is one.
    pub fn fulcrum_world(&self) -> Option<Point3<f64>> {
        self.refined
    }

    /// Forgets the refined estimate.
    pub fn reset(&mut self) {
        self.refined = None;
    }
}

/// Any [`FulcrumEstimator`] followed by the [`FulcrumRefinement`]: reports the refined fulcrum,
/// and keeps the inner one reachable through [`Refined::inner`].
#[derive(Debug, Clone)]
pub struct Refined<E> {
    inner: E,
    refinement: FulcrumRefinement,
}

impl<E: FulcrumEstimator> Refined<E> {
    /// Wraps `inner` with correction gain γ.
    pub fn new(inner: E, gain: f64) -> Result<Self, ParamError> {
        Ok(Self {
            inner,
            refinement: FulcrumRefinement::new(gain)?,
        })
    }

    /// The wrapped estimator.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The refinement stage.
    pub fn refinement(&self) -> &FulcrumRefinement {
        &self.refinement
    }
}

impl<E: FulcrumEstimator> FulcrumEstimator for Refined<E> {
    /// Updates the inner estimator, then refines its current estimate on every valid
    /// measurement, also when the inner one held its estimate (Dong between stored axes): the
    /// refinement is what keeps a still instrument's fulcrum on its axis.
    fn update(&mut self, m: &Measurement) -> UpdateOutcome {
        let inner = self.inner.update(m);
        match (inner, self.inner.fulcrum_world()) {
            (UpdateOutcome::Rejected(_), _) | (_, None) => inner,
            (_, Some(f)) => {
                self.refinement.update(&f, m);
                UpdateOutcome::Updated
            }
        }
    }

    fn fulcrum_world(&self) -> Option<Point3<f64>> {
        self.refinement.fulcrum_world()
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.refinement.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// A fixed, wrong fulcrum: what an estimator stuck off the axis would report.
    struct Stuck(Point3<f64>);
    impl FulcrumEstimator for Stuck {
        fn update(&mut self, _: &Measurement) -> UpdateOutcome {
            UpdateOutcome::Unchanged
        }
        fn fulcrum_world(&self) -> Option<Point3<f64>> {
            Some(self.0)
        }
        fn reset(&mut self) {}
    }

    #[test]
    fn converges_geometrically_onto_a_still_axis() {
        let gain = 0.01;
        let off_axis = Point3::new(0.03, -0.02, 0.05);
        let mut r = Refined::new(Stuck(off_axis), gain).expect("valid");
        let p = Point3::new(0.0, 0.0, 0.3);
        let m = Measurement::new(0.0, p, -Vector3::z()).expect("valid");
        let projection = FulcrumRefinement::project(&off_axis, &m);
        assert!((projection - Point3::new(0.0, 0.0, 0.05)).norm() < 1e-15);
        for k in 0..500 {
            let m = Measurement::new(k as f64 * 1e-3, p, -Vector3::z()).expect("valid");
            r.update(&m);
        }
        // Starts at the projection, which is a fixed point for a still axis.
        let fr = r.fulcrum_world().expect("refined");
        assert!((fr - projection).norm() < 1e-15);
        assert_eq!(r.inner().fulcrum_world(), Some(off_axis));
    }

    #[test]
    fn follows_a_jump_of_the_axis_with_gain_gamma() {
        let gain = 0.02;
        let mut refine = FulcrumRefinement::new(gain).expect("valid");
        let f = Point3::new(0.0, 0.0, 0.05);
        let m0 = Measurement::new(0.0, Point3::new(0.0, 0.0, 0.3), -Vector3::z()).expect("valid");
        refine.update(&f, &m0);
        // The axis jumps 1 cm sideways: the distance to the new axis shrinks by (1 − γ) per step.
        let m1 = Measurement::new(0.0, Point3::new(0.01, 0.0, 0.3), -Vector3::z()).expect("valid");
        let n = 200;
        for _ in 0..n {
            refine.update(&f, &m1);
        }
        let fr = refine.fulcrum_world().expect("refined");
        let expected = 0.01 * (1.0 - (1.0 - gain).powi(n));
        assert!((fr.x - expected).abs() < 1e-12, "{} vs {expected}", fr.x);
    }

    #[test]
    fn gain_outside_unit_interval_is_refused() {
        assert!(FulcrumRefinement::new(0.0).is_err());
        assert!(FulcrumRefinement::new(1.0).is_err());
        assert!(FulcrumRefinement::new(f64::NAN).is_err());
    }
}
