//! Property tests of the estimators on random geometry.

use fulcrum_estimation::*;
use nalgebra::{Point3, Unit, Vector3};
use proptest::prelude::*;

fn unit(v: [f64; 3]) -> Option<Unit<Vector3<f64>>> {
    Unit::try_new(Vector3::from(v), 1e-3)
}

proptest! {
    /// Random lines through a known point recover it exactly (up to rounding), whatever n.
    #[test]
    fn dong_recovers_the_common_point_of_random_lines(
        f in proptest::array::uniform3(-0.5f64..0.5),
        dirs in proptest::collection::vec(proptest::array::uniform3(-1.0f64..1.0), 3..40),
        depths in proptest::collection::vec(0.05f64..0.5, 40),
        n in 3usize..30,
    ) {
        let f = Point3::from(f);
        let mut dong = DongLeastSquares::new(DongParams {
            buffer_len: n,
            // Every random axis is "motion".
            gate: MotionGate { min_translation: 1e-9, min_rotation: 1e-9 },
            ..DongParams::default()
        }).expect("valid");
        let mut used = 0;
        for (k, (d, depth)) in dirs.iter().zip(&depths).enumerate() {
            let Some(u) = unit(*d) else { continue };
            let p = f - u.into_inner() * *depth;
            dong.update(&Measurement::new(k as f64, p, u.into_inner()).expect("valid"));
            used += 1;
        }
        prop_assume!(used >= 3);
        if let Some(est) = dong.fulcrum_world() {
            // Exact lines: the only error is rounding in a system whose conditioning is ≥ 1e-4.
            prop_assert!((est - f).norm() < 1e-8, "error {}", (est - f).norm());
            prop_assert!(dong.rms_residual() < 1e-6);
        }
    }

    /// The EKF never produces a non-finite state, whatever the (valid) measurements.
    #[test]
    fn ekf_state_stays_finite_on_arbitrary_valid_input(
        stream in proptest::collection::vec(
            (proptest::array::uniform3(-1.0f64..1.0), proptest::array::uniform3(-1.0f64..1.0)),
            1..200,
        ),
    ) {
        let mut ekf = FulcrumEkf::new(EkfParams::default()).expect("valid");
        for (k, (p, d)) in stream.iter().enumerate() {
            let Ok(m) = Measurement::new(k as f64 * 1e-3, Point3::from(*p), Vector3::from(*d)) else {
                continue;
            };
            ekf.update(&m);
            let f = ekf.fulcrum_world().expect("initialised");
            prop_assert!(f.coords.iter().all(|v| v.is_finite()));
            let cov = ekf.covariance().expect("initialised");
            prop_assert!(cov.iter().all(|v| v.is_finite()));
        }
    }

    /// Refinement over any estimator lands on the still axis.
    #[test]
    fn refined_estimate_lies_on_a_still_axis(
        off in proptest::array::uniform3(-0.1f64..0.1),
        d in proptest::array::uniform3(-1.0f64..1.0),
    ) {
        let Some(u) = unit(d) else { return Ok(()) };
        struct Fixed(Point3<f64>);
        impl FulcrumEstimator for Fixed {
            fn update(&mut self, _: &Measurement) -> UpdateOutcome { UpdateOutcome::Unchanged }
            fn fulcrum_world(&self) -> Option<Point3<f64>> { Some(self.0) }
            fn reset(&mut self) {}
        }
        let p = Point3::new(0.0, 0.0, 0.3);
        let mut r = Refined::new(Fixed(p + u.into_inner() * 0.2 + Vector3::from(off)), 0.05).expect("valid");
        for k in 0..300 {
            r.update(&Measurement::new(k as f64, p, u.into_inner()).expect("valid"));
        }
        let axis = Axis { p_world: p, dir_world: u };
        prop_assert!(axis.distance_to(&r.fulcrum_world().expect("refined")) < 1e-12);
    }
}
