//! The exponentially stiffening lateral wall.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState};
use super::{FitParameter, FitSpec, LateralModel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Exponentially stiffening lateral spring with linear damping:
/// `|F| = k δ₀ (e^{|δ|/δ₀} − 1)` against the deflection (≈ `k |δ|` for `|δ| ≪ δ₀`).
///
/// Scene: `lateral = { kind = "exponential", stiffness = 5000.0, length = 0.005, damping = 10.0 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExponentialStiffening {
    /// Stiffness at zero deflection k, N/m.
    pub stiffness: f64,
    /// Deflection over which the stiffness grows by e, m.
    pub length: f64,
    /// Lateral damping, N·s/m (default: 0).
    #[serde(default)]
    pub damping: f64,
}

impl ExponentialStiffening {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness", self.stiffness)?;
        Invalid::positive("length", self.length)?;
        Invalid::non_negative("damping", self.damping)
    }
}

impl ExponentialStiffening {
    /// How `fulcrum fit-wall` fits it: `k` and `δ₀` positive (logs), `c` free; from the secant
    /// stiffness, `δ₀` the largest deflection, no damping.
    pub const FIT: FitSpec<LateralModel> = FitSpec {
        parameters: &[
            FitParameter::log("stiffness", "N/m"),
            FitParameter::log("length", "m"),
            FitParameter::free("damping", "N·s/m"),
        ],
        start: |r| vec![r.secant_stiffness.ln(), r.max_deflection.ln(), 0.0],
        model: |p| {
            LateralModel::Exponential(ExponentialStiffening {
                stiffness: p[0],
                length: p[1],
                damping: p[2],
            })
        },
    };
}

impl BodyWall for ExponentialStiffening {
    /// The small-deflection stiffness and the damping are implicit; the stiffening is explicit.
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self.stiffness,
            damping: self.damping,
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let d = s.lateral_offset();
        let x = d.norm();
        let elastic = if x > 0.0 {
            -d / x * (self.stiffness * self.length * (x / self.length).exp_m1())
        } else {
            Vector3::zeros()
        };
        BodyWallWrench {
            force_world: elastic - s.lateral_velocity() * self.damping,
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let x = s.lateral_offset().norm();
        self.stiffness * self.length * (self.length * (x / self.length).exp_m1() - x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body_wall::test_support::shaft;
    use proptest::prelude::*;

    const WALL: ExponentialStiffening = ExponentialStiffening {
        stiffness: 3000.0,
        length: 0.004,
        damping: 6.0,
    };

    /// `|F| = k δ₀ (e^{|δ|/δ₀} − 1)` against δ, at deflections where the exponential is a whole
    /// number: |δ| = δ₀ ln 2 gives `k δ₀`, δ₀ ln 5 gives `4 k δ₀`, in an oblique direction.
    #[test]
    fn force_at_known_deflections_is_the_closed_form() {
        let dir = Vector3::new(0.6, -0.8, 0.0);
        let (k, l) = (WALL.stiffness, WALL.length);
        for (x, magnitude) in [
            (l * 2f64.ln(), k * l),
            (l * 5f64.ln(), 4.0 * k * l),
            (l, k * l * (std::f64::consts::E - 1.0)),
        ] {
            let f = WALL
                .wrench(&shaft(dir * x, Vector3::zeros()), 1e-3)
                .force_world;
            assert!(
                (f + dir * magnitude).norm() < 1e-12 * magnitude,
                "{x}: {f:?}"
            );
        }
        // The damping adds −c v⊥ (the axial part of v ignored).
        let x = l * 2f64.ln();
        let v = Vector3::new(0.02, 0.01, -0.5);
        let f = WALL.wrench(&shaft(dir * x, v), 1e-3).force_world;
        let expected = -dir * (k * l) - Vector3::new(0.02, 0.01, 0.0) * 6.0;
        assert!((f - expected).norm() < 1e-12, "{f:?}");
    }

    /// No deflection and no lateral velocity, no force (the `x = 0` branch); at zero deflection
    /// a lateral velocity meets the damper alone.
    #[test]
    fn zero_deflection_gives_only_the_damping() {
        let still = shaft(Vector3::zeros(), Vector3::zeros());
        assert_eq!(WALL.wrench(&still, 1e-3).force_world, Vector3::zeros());
        assert!(WALL.stored_energy(&still).abs() < 1e-18);
        let moving = shaft(Vector3::zeros(), Vector3::new(0.0, 0.1, 0.0));
        let f = WALL.wrench(&moving, 1e-3).force_world;
        assert!((f - Vector3::new(0.0, -0.6, 0.0)).norm() < 1e-15, "{f:?}");
    }

    /// `E(x) = k δ₀ (δ₀ (e^{x/δ₀} − 1) − x)`, the integral of the force: at x = δ₀ ln 2,
    /// `k δ₀² (1 − ln 2)`.
    #[test]
    fn energy_at_a_known_deflection() {
        let (k, l) = (WALL.stiffness, WALL.length);
        let x = l * 2f64.ln();
        let e = WALL.stored_energy(&shaft(Vector3::new(0.0, x, 0.0), Vector3::zeros()));
        let expected = k * l * l * (1.0 - 2f64.ln());
        assert!((e - expected).abs() < 1e-12 * expected, "{e} vs {expected}");
    }

    /// The declared implicit part is the small-deflection spring `k` and the damper `c` (the
    /// stiffening is explicit, as its doc says): `c` is ∂F/∂v everywhere, `k` is ∂F/∂δ at δ = 0,
    /// and away from 0 the radial tangent is `k e^{x/δ₀}` (central differences; h = 1e-8 m
    /// against δ₀ = 4 mm: truncation ~ (h/δ₀)², rounding ~1e-8 relative).
    #[test]
    fn implicit_lateral_is_the_tangent_at_zero_deflection_and_the_damping() {
        let i = WALL.implicit_lateral(1e-3);
        assert_eq!(i.stiff_axis, None);
        let f = |d: Vector3<f64>, v: Vector3<f64>| WALL.wrench(&shaft(d, v), 1e-3).force_world;
        let h = 1e-8;
        let x = Vector3::x();
        // At 0: odd in δ, the central difference is the slope through the origin.
        let k0 = -(f(x * h, Vector3::zeros()) - f(-x * h, Vector3::zeros())).x / (2.0 * h);
        assert!((k0 - i.stiffness).abs() < 1e-5 * i.stiffness, "{k0}");
        for d in [0.001, 0.004, 0.01] {
            let kd = -(f(x * (d + h), Vector3::zeros()) - f(x * (d - h), Vector3::zeros())).x
                / (2.0 * h);
            let tangent = WALL.stiffness * (d / WALL.length).exp();
            assert!(
                (kd - tangent).abs() < 1e-5 * tangent,
                "{d}: {kd} vs {tangent}"
            );
            assert!(i.stiffness <= kd, "the explicit rest stiffens");
            let dv = 1e-4;
            let v0 = Vector3::new(0.01, -0.02, 0.0);
            for a in [Vector3::x(), Vector3::y()] {
                let cv = -(f(x * d, v0 + a * dv) - f(x * d, v0 - a * dv)) / (2.0 * dv);
                assert!((cv - a * i.damping).norm() < 1e-8, "{cv:?}");
            }
        }
    }

    proptest! {
        /// At rest the force points straight back along δ and stiffens: `|F| ≥ k |δ|`
        /// (e^y − 1 ≥ y), and it is the closed form.
        #[test]
        fn the_force_opposes_the_deflection_and_stiffens(
            k in 1.0f64..1e4, l in 1e-3f64..0.02,
            dx in -0.02f64..0.02, dy in -0.02f64..0.02,
        ) {
            let m = ExponentialStiffening { stiffness: k, length: l, damping: 3.0 };
            let d = Vector3::new(dx, dy, 0.0);
            let x = d.norm();
            // Above 1 µm: `e^y − 1` written out loses ~1e-16/y to cancellation.
            prop_assume!(x > 1e-6);
            let f = m.wrench(&shaft(d, Vector3::zeros()), 1e-3).force_world;
            let magnitude = k * l * ((x / l).exp() - 1.0);
            prop_assert!(f.dot(&d) < 0.0);
            prop_assert!(f.cross(&d).norm() <= 1e-12 * f.norm() * x);
            prop_assert!((f.norm() - magnitude).abs() <= 1e-9 * magnitude);
            prop_assert!(f.norm() >= k * x * (1.0 - 1e-12));
        }
    }
}
