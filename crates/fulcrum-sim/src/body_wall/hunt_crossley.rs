//! The Hunt–Crossley lateral wall: nonlinear contact damping of soft tissue.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState};
use super::{FitParameter, FitSpec, LateralModel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Hunt–Crossley (1975): along the deflection δ = |δ⃗|, `F = k δⁿ + λ δⁿ δ̇` against it, where
/// `δ̇ = v⊥ · δ̂` is the rate of deflection. The damping grows with the deflection, so the force
/// is continuous at δ = 0 (no jump on contact, unlike Kelvin–Voigt), and the hysteresis loop
/// scales with the depth as measured on soft tissue. The total is clamped at 0 (the wall never
/// pulls on the shaft during fast unloading), as in the contact model.
///
/// Its stored energy is `k δⁿ⁺¹/(n + 1)`. To the implicit trocar joint it declares its tangent at
/// the last step's deflection, `n k δⁿ⁻¹` and `λ δⁿ` (the explicit rest is the curvature over one
/// step): a stiff exponent at depth then stays stable at one substep.
///
/// Scene: `lateral = { kind = "hunt-crossley", stiffness = 2.0e5, exponent = 1.5, damping = 2000.0 }`
/// (`stiffness` in N/mⁿ, `damping` λ in N·s/mⁿ⁺¹).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HuntCrossley {
    /// k, N/mⁿ.
    pub stiffness: f64,
    /// n (1: a linear spring with deflection-proportional damping; 1.5: Hertzian contact).
    pub exponent: f64,
    /// λ, N·s/mⁿ⁺¹ (default: 0).
    #[serde(default)]
    pub damping: f64,
    /// The deflection at the end of the last step (for the tangent declared to the solver).
    #[serde(skip)]
    last_deflection: f64,
}

impl HuntCrossley {
    /// A model at rest.
    pub fn new(stiffness: f64, exponent: f64, damping: f64) -> Self {
        Self {
            stiffness,
            exponent,
            damping,
            last_deflection: 0.0,
        }
    }

    /// Checks the parameters (1 ≤ n ≤ 4: below 1 the tangent stiffness is infinite at 0).
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness", self.stiffness)?;
        if !(self.exponent.is_finite() && (1.0..=4.0).contains(&self.exponent)) {
            return Err(Invalid {
                field: "exponent",
                value: self.exponent,
                requirement: "in [1, 4]",
            });
        }
        Invalid::non_negative("damping", self.damping)
    }

    /// The force magnitude at deflection `x` ≥ 0 and deflection rate `rate`, N (≥ 0).
    pub fn magnitude(&self, x: f64, rate: f64) -> f64 {
        let xn = x.powf(self.exponent);
        (self.stiffness * xn + self.damping * xn * rate).max(0.0)
    }
}

impl HuntCrossley {
    /// How `fulcrum fit-wall` fits it: `k` positive (log), `n` in (1, 4), `λ` free; from
    /// `n = 1.5` (the logit of 1/6), `k` from the secant at the largest deflection, no damping.
    pub const FIT: FitSpec<LateralModel> = FitSpec {
        parameters: &[
            FitParameter::log("stiffness", "N/m^n"),
            FitParameter::logistic("exponent", "", 1.0, 4.0),
            FitParameter::free("damping", "N·s/m^(n+1)"),
        ],
        start: |r| {
            vec![
                (r.secant_stiffness / r.max_deflection.sqrt()).ln(),
                -(5.0f64).ln(),
                0.0,
            ]
        },
        model: |p| LateralModel::HuntCrossley(HuntCrossley::new(p[0], p[1], p[2])),
    };
}

impl BodyWall for HuntCrossley {
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        let x = self.last_deflection;
        let n = self.exponent;
        ImplicitLateral {
            stiffness: n * self.stiffness * x.powf(n - 1.0),
            damping: self.damping * x.powf(n),
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let d = s.lateral_offset();
        let x = d.norm();
        let force_world = if x > 0.0 {
            let dir = d / x;
            -dir * self.magnitude(x, s.lateral_velocity().dot(&dir))
        } else {
            Vector3::zeros()
        };
        BodyWallWrench {
            force_world,
            torque_world: Vector3::zeros(),
        }
    }
    fn advance(&mut self, s: &ShaftState, _dt: f64) {
        self.last_deflection = s.lateral_offset().norm();
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let x = s.lateral_offset().norm();
        self.stiffness * x.powf(self.exponent + 1.0) / (self.exponent + 1.0)
    }
    fn reset(&mut self) {
        self.last_deflection = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body_wall::test_support::shaft;
    use proptest::prelude::*;

    /// `F = k δⁿ + λ δⁿ δ̇` against δ, `δ̇ = v⊥·δ̂`: with n = 2, k = 1e5, λ = 2e4 and a rate of
    /// 0.05 m/s, `|F| = δ² (1e5 + 1e3)`; motion across δ̂ (and along the shaft) does not count.
    #[test]
    fn force_at_known_deflections_is_the_closed_form() {
        let m = HuntCrossley::new(1e5, 2.0, 2e4);
        let dir = Vector3::new(0.6, 0.8, 0.0);
        let across = Vector3::new(-0.8, 0.6, 0.0);
        let v = dir * 0.05 + across * 0.3 + Vector3::z() * 0.2;
        for (x, magnitude) in [(0.001, 0.101), (0.002, 0.404), (0.003, 0.909)] {
            let f = m.wrench(&shaft(dir * x, v), 1e-3).force_world;
            assert!((f + dir * magnitude).norm() < 1e-12, "{x}: {f:?}");
        }
        // n = 1: a linear spring with deflection-proportional damping, k x + λ x ẋ.
        let m = HuntCrossley::new(2000.0, 1.0, 5e4);
        let f = m.wrench(&shaft(dir * 0.002, v), 1e-3).force_world;
        let magnitude = 2000.0 * 0.002 + 5e4 * 0.002 * 0.05;
        assert!((f + dir * magnitude).norm() < 1e-12, "{f:?}");
    }

    /// Zero at zero deflection whatever the velocity, and zero at rest.
    #[test]
    fn no_deflection_no_force() {
        let m = HuntCrossley::new(1e5, 1.5, 2e4);
        for v in [Vector3::zeros(), Vector3::new(0.3, -0.2, 0.1)] {
            assert_eq!(
                m.wrench(&shaft(Vector3::zeros(), v), 1e-3).force_world,
                Vector3::zeros()
            );
        }
        assert!(
            m.stored_energy(&shaft(Vector3::zeros(), Vector3::zeros()))
                .abs()
                < 1e-18
        );
        // Unloading at exactly δ̇ = −k/λ the two terms cancel: 0, and no pull beyond.
        let d = Vector3::new(0.002, 0.0, 0.0);
        for rate in [-5.0, -6.0] {
            let f = m
                .wrench(&shaft(d, Vector3::new(rate, 0.0, 0.0)), 1e-3)
                .force_world;
            assert!(f.norm() < 1e-12, "{rate}: {f:?}");
        }
    }

    /// `E = k δⁿ⁺¹/(n + 1)`, whose derivative is the elastic force `k δⁿ` (n = 3; central
    /// differences with h = 1e-8 m at 4 mm: truncation ~(h/δ)², rounding ~1e-9 relative).
    #[test]
    fn energy_is_the_integral_of_the_elastic_force() {
        let m = HuntCrossley::new(4e7, 3.0, 0.0);
        let x: f64 = 0.004;
        let e = |x: f64| m.stored_energy(&shaft(Vector3::new(0.0, x, 0.0), Vector3::zeros()));
        assert!((e(x) - 4e7 * x.powi(4) / 4.0).abs() < 1e-15);
        let h = 1e-8;
        let de = (e(x + h) - e(x - h)) / (2.0 * h);
        let elastic = 4e7 * x.powi(3);
        assert!((de - elastic).abs() < 1e-6 * elastic, "{de} vs {elastic}");
    }

    /// After a step at δ the declared tangent is the wrench's: radially ∂|F|/∂δ = n k δⁿ⁻¹ at
    /// δ̇ = 0 and ∂|F|/∂δ̇ = λ δⁿ (central differences: h = 1e-8 m at 3 mm, rate step 1e-4 m/s
    /// on a force linear in the rate).
    #[test]
    fn implicit_lateral_is_the_tangent_at_the_last_deflection() {
        let mut m = HuntCrossley::new(2e5, 2.5, 3e4);
        let x = 0.003;
        let at = |x: f64, rate: f64| {
            -m.wrench(
                &shaft(Vector3::new(x, 0.0, 0.0), Vector3::new(rate, 0.0, 0.0)),
                1e-3,
            )
            .force_world
            .x
        };
        let h = 1e-8;
        let k_fd = (at(x + h, 0.0) - at(x - h, 0.0)) / (2.0 * h);
        let c_fd = (at(x, 1e-4) - at(x, -1e-4)) / 2e-4;
        m.advance(&shaft(Vector3::new(x, 0.0, 0.0), Vector3::zeros()), 1e-3);
        let i = m.implicit_lateral(1e-3);
        let k_closed = 2.5 * 2e5 * x.powf(1.5);
        let c_closed = 3e4 * x.powf(2.5);
        assert!((i.stiffness - k_closed).abs() < 1e-12 * k_closed);
        assert!((i.damping - c_closed).abs() < 1e-12 * c_closed);
        assert!((k_fd - i.stiffness).abs() < 1e-6 * i.stiffness, "{k_fd}");
        assert!((c_fd - i.damping).abs() < 1e-8 * i.damping, "{c_fd}");
        assert_eq!(i.stiff_axis, None);
    }

    /// `reset` forgets the last deflection: the declared tangent is a fresh model's again
    /// (0 for n > 1, `k` for n = 1).
    #[test]
    fn reset_forgets_the_last_deflection() {
        for (n, k0) in [(2.0, 0.0), (1.0, 7000.0)] {
            let fresh = HuntCrossley::new(7000.0, n, 100.0);
            let mut m = fresh;
            m.advance(
                &shaft(Vector3::new(0.004, 0.0, 0.0), Vector3::zeros()),
                1e-3,
            );
            assert!(m.implicit_lateral(1e-3).damping > 0.0);
            m.reset();
            assert_eq!(m, fresh);
            let i = m.implicit_lateral(1e-3);
            assert!(
                (i.stiffness - k0).abs() < 1e-12 && i.damping.abs() < 1e-18,
                "{i:?}"
            );
        }
    }

    proptest! {
        /// Never pulls: whatever the deflection and velocity, the force is along −δ̂ (F·δ ≤ 0,
        /// F × δ = 0), and its magnitude is `max(0, k δⁿ + λ δⁿ δ̇)`.
        #[test]
        fn the_force_never_pulls(
            k in 0.0f64..1e6, n in 1.0f64..4.0, lambda in 0.0f64..1e5,
            dx in -0.01f64..0.01, dy in -0.01f64..0.01,
            vx in -2.0f64..2.0, vy in -2.0f64..2.0,
        ) {
            let m = HuntCrossley::new(k, n, lambda);
            let (d, v) = (Vector3::new(dx, dy, 0.0), Vector3::new(vx, vy, 0.0));
            let x = d.norm();
            prop_assume!(x > 0.0);
            let f = m.wrench(&shaft(d, v), 1e-3).force_world;
            prop_assert!(f.dot(&d) <= 0.0);
            prop_assert!(f.cross(&d).norm() <= 1e-12 * f.norm() * x);
            let rate = v.dot(&d) / x;
            let expected = (k * x.powf(n) + lambda * x.powf(n) * rate).max(0.0);
            prop_assert!((f.norm() - expected).abs() <= 1e-12 * (1.0 + expected));
        }
    }
}
