//! The linear (Kelvin–Voigt) lateral wall.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState};
use super::{FitParameter, FitSpec, LateralModel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Linear lateral spring-damper (Kelvin–Voigt): `F = −k δ − c v⊥` (default model).
///
/// Scene: `lateral = { kind = "linear", stiffness = 2000.0, damping = 5.0 }` (`kelvin-voigt`
/// is the same model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearSpringDamper {
    /// Lateral stiffness k, N/m.
    pub stiffness: f64,
    /// Lateral damping c, N·s/m (default: 0).
    #[serde(default)]
    pub damping: f64,
}

impl LinearSpringDamper {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness", self.stiffness)?;
        Invalid::non_negative("damping", self.damping)
    }
}

impl LinearSpringDamper {
    /// How `fulcrum fit-wall` fits it: `k` and `c` as they are, from the secant stiffness and no
    /// damping.
    pub const FIT: FitSpec<LateralModel> = FitSpec {
        parameters: &[
            FitParameter::free("stiffness", "N/m"),
            FitParameter::free("damping", "N·s/m"),
        ],
        start: |r| vec![r.secant_stiffness, 0.0],
        model: |p| {
            LateralModel::Linear(LinearSpringDamper {
                stiffness: p[0],
                damping: p[1],
            })
        },
    };
}

impl BodyWall for LinearSpringDamper {
    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self.stiffness,
            damping: self.damping,
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        BodyWallWrench {
            force_world: -s.lateral_offset() * self.stiffness - s.lateral_velocity() * self.damping,
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        0.5 * self.stiffness * s.lateral_offset().norm_squared()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Unit};
    use proptest::prelude::*;

    /// A shaft along `dir` whose crossing point is `offset` (⟂ to `dir`) from the incision at the
    /// origin, 0.2 m below the wrist, the crossing moving with `v`.
    fn shaft(dir: Vector3<f64>, offset: Vector3<f64>, v: Vector3<f64>) -> ShaftState {
        let dir = Unit::new_normalize(dir);
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: Vector3::zeros(),
            wrist_world: Point3::from(offset) - dir.into_inner() * 0.2,
            dir_world: dir,
            crossing_velocity_world: v,
            angular_velocity_world: Vector3::zeros(),
        }
    }

    fn vertical(offset: Vector3<f64>, v: Vector3<f64>) -> ShaftState {
        shaft(-Vector3::z(), offset, v)
    }

    const WALL: LinearSpringDamper = LinearSpringDamper {
        stiffness: 2000.0,
        damping: 5.0,
    };

    /// `F = −k δ − c v⊥` on an inclined shaft: the deflection and the velocity ⟂ to the axis
    /// count, the sliding along it does not.
    #[test]
    fn force_is_minus_k_delta_minus_c_lateral_velocity_on_an_inclined_shaft() {
        let dir = Vector3::new(0.6, 0.0, -0.8);
        // ⟂ to dir: (0.8, 0, 0.6) and y.
        let offset = Vector3::new(0.8, 0.0, 0.6) * 0.002 + Vector3::y() * 0.001;
        let v = Vector3::y() * 0.05 + dir * 0.3;
        let s = shaft(dir, offset, v);
        let w = WALL.wrench(&s, 1e-3);
        // −2000 (0.0016, 0.001, 0.0012) − 5 (0, 0.05, 0).
        let expected = Vector3::new(-3.2, -2.25, -2.4);
        assert!((w.force_world - expected).norm() < 1e-12, "{w:?}");
        assert_eq!(w.torque_world, Vector3::zeros());
    }

    /// No deflection and no lateral velocity, no force — sliding along the shaft included.
    #[test]
    fn no_deflection_and_no_lateral_velocity_give_no_force() {
        let still = vertical(Vector3::zeros(), Vector3::zeros());
        assert_eq!(WALL.wrench(&still, 1e-3).force_world, Vector3::zeros());
        assert_eq!(WALL.stored_energy(&still), 0.0);
        let sliding = vertical(Vector3::zeros(), Vector3::new(0.0, 0.0, -0.4));
        assert!(WALL.wrench(&sliding, 1e-3).force_world.norm() < 1e-15);
    }

    /// `E = ½ k |δ|²`, and its gradient is minus the elastic force (central differences,
    /// h = 1e-7 m: exact for a quadratic up to rounding, ~1e-9 N).
    #[test]
    fn energy_is_half_k_delta_squared_and_its_gradient_is_the_spring_force() {
        let d = Vector3::new(0.003, -0.001, 0.0);
        let e = |d: Vector3<f64>| WALL.stored_energy(&vertical(d, Vector3::zeros()));
        assert!((e(d) - 0.5 * 2000.0 * 1e-5).abs() < 1e-15);
        let f = WALL
            .wrench(&vertical(d, Vector3::zeros()), 1e-3)
            .force_world;
        let h = 1e-7;
        for axis in [Vector3::x(), Vector3::y()] {
            let de = (e(d + axis * h) - e(d - axis * h)) / (2.0 * h);
            assert!((de + f.dot(&axis)).abs() < 1e-8, "{de} vs {f:?}");
        }
    }

    /// The whole model is the implicit spring-damper: its declared `k`, `c` are the wrench's
    /// Jacobians in δ and v (central differences, exact for a linear map up to rounding), and the
    /// joint's force equals the wrench (nothing left explicit).
    #[test]
    fn implicit_lateral_is_the_tangent_and_all_of_the_force() {
        let i = WALL.implicit_lateral(1e-3);
        assert_eq!(i.stiff_axis, None);
        let (d, v) = (
            Vector3::new(0.002, 0.001, 0.0),
            Vector3::new(-0.03, 0.07, 0.0),
        );
        let f = |d: Vector3<f64>, v: Vector3<f64>| WALL.wrench(&vertical(d, v), 1e-3).force_world;
        let h = 1e-6;
        for a in [Vector3::x(), Vector3::y()] {
            let kd = -(f(d + a * h, v) - f(d - a * h, v)) / (2.0 * h);
            let cv = -(f(d, v + a * h) - f(d, v - a * h)) / (2.0 * h);
            assert!((kd - a * i.stiffness).norm() < 1e-6, "{kd:?}");
            assert!((cv - a * i.damping).norm() < 1e-6, "{cv:?}");
        }
        let s = vertical(d, v);
        assert!((i.force(&s) - f(d, v)).norm() < 1e-12);
    }

    /// Stateless: stepping and resetting change nothing.
    #[test]
    fn advance_and_reset_leave_it_unchanged() {
        let s = vertical(Vector3::new(0.002, 0.0, 0.0), Vector3::new(0.1, 0.0, 0.0));
        let mut m = WALL;
        let before = m.wrench(&s, 1e-3);
        m.advance(&s, 1e-3);
        assert_eq!(m.wrench(&s, 1e-3), before);
        m.reset();
        assert_eq!(m, WALL);
    }

    proptest! {
        /// Passivity: at rest the force points straight back, `F·δ = −k |δ|²`; with no
        /// deflection the damper only takes power, `F·v = −c |v⊥|²`.
        #[test]
        fn the_spring_pulls_back_and_the_damper_dissipates(
            k in 0.0f64..1e4, c in 0.0f64..50.0,
            dx in -0.01f64..0.01, dy in -0.01f64..0.01,
            vx in -0.5f64..0.5, vy in -0.5f64..0.5, vz in -0.5f64..0.5,
        ) {
            let m = LinearSpringDamper { stiffness: k, damping: c };
            let d = Vector3::new(dx, dy, 0.0);
            let f = m.wrench(&vertical(d, Vector3::zeros()), 1e-3).force_world;
            let tol = 1e-12 * (1.0 + k * d.norm_squared());
            prop_assert!((f.dot(&d) + k * d.norm_squared()).abs() < tol);
            prop_assert!(f.cross(&d).norm() < tol);
            let v = Vector3::new(vx, vy, vz);
            let f = m.wrench(&vertical(Vector3::zeros(), v), 1e-3).force_world;
            let v_lat = Vector3::new(vx, vy, 0.0);
            prop_assert!((f.dot(&v) + c * v_lat.norm_squared()).abs() < 1e-12 * (1.0 + c));
        }
    }
}
