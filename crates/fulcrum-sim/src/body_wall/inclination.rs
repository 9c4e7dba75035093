//! The moment resisting inclination.

use super::{BodyWall, BodyWallWrench, Invalid, ShaftState};
use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

/// `[body_wall.inclination]`: the moment's parameters as a scene gives them (the rest direction
/// is the instrument's at the start).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InclinationSection {
    /// N·m/rad.
    pub stiffness: f64,
    /// N·m·s/rad (default: 0).
    #[serde(default)]
    pub damping: f64,
}

impl InclinationSection {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness", self.stiffness)?;
        Invalid::non_negative("damping", self.damping)
    }

    /// The moment about the rest direction `rest_dir_world`.
    pub fn build(&self, rest_dir_world: Unit<Vector3<f64>>) -> InclinationMoment {
        InclinationMoment {
            stiffness: self.stiffness,
            damping: self.damping,
            rest_dir_world,
        }
    }
}

/// A moment resisting inclination away from the wall's rest direction:
/// `M = k θ (i × r)/‖i × r‖` with θ the angle between the axis `i` and the rest direction `r`,
/// plus rotational damping on the angular velocity ⟂ to the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InclinationMoment {
    /// Rotational stiffness, N·m/rad.
    pub stiffness: f64,
    /// Rotational damping, N·m·s/rad.
    pub damping: f64,
    /// Direction the instrument has when the wall is unloaded (world, unit).
    pub rest_dir_world: Unit<Vector3<f64>>,
}

impl BodyWall for InclinationMoment {
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let i = s.dir_world.into_inner();
        let axis = i.cross(&self.rest_dir_world);
        let sin = axis.norm();
        let angle = sin.atan2(i.dot(&self.rest_dir_world));
        let elastic = if sin > 1e-12 {
            axis * (self.stiffness * angle / sin)
        } else {
            Vector3::zeros()
        };
        let w = s.angular_velocity_world;
        let w_perp = w - i * w.dot(&i);
        BodyWallWrench {
            force_world: Vector3::zeros(),
            torque_world: elastic - w_perp * self.damping,
        }
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        0.5 * self.stiffness * s.dir_world.angle(&self.rest_dir_world).powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body_wall::ImplicitLateral;
    use nalgebra::{Point3, UnitQuaternion};
    use proptest::prelude::*;

    /// A shaft along `dir` through the incision, turning with `w`.
    fn shaft(dir: Unit<Vector3<f64>>, w: Vector3<f64>) -> ShaftState {
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: Vector3::zeros(),
            wrist_world: Point3::from(-dir.into_inner() * 0.2),
            dir_world: dir,
            crossing_velocity_world: Vector3::zeros(),
            angular_velocity_world: w,
        }
    }

    fn rest() -> Unit<Vector3<f64>> {
        Unit::new_normalize(Vector3::new(0.2, -0.3, -0.9))
    }

    fn moment(k: f64, c: f64) -> InclinationMoment {
        InclinationSection {
            stiffness: k,
            damping: c,
        }
        .build(rest())
    }

    /// At the rest direction: no moment and no energy, and a spin about the axis itself is not
    /// damped (only the angular velocity ⟂ to the axis is).
    #[test]
    fn zero_at_the_rest_direction() {
        let m = moment(0.5, 0.1);
        let spin = rest().into_inner() * 3.0;
        let w = m.wrench(&shaft(rest(), spin), 1e-3);
        assert!(w.torque_world.norm() < 1e-15, "{w:?}");
        assert_eq!(w.force_world, Vector3::zeros());
        assert!(m.stored_energy(&shaft(rest(), Vector3::zeros())).abs() < 1e-18);
    }

    /// `M = k θ (i × r)/‖i × r‖`: the axis turned by θ about u (⟂ r) from the rest direction,
    /// `i = R(u, θ) r`, has `i × r = −sin θ u`, so `M = −k θ u` — linear in θ, also beyond
    /// π/2 (the angle is an atan2, not an asin) — and `E = ½ k θ²`.
    #[test]
    fn the_moment_grows_as_k_theta_about_the_turn() {
        let k = 0.7;
        let m = moment(k, 0.0);
        let u = Unit::new_normalize(rest().cross(&Vector3::x()));
        for theta in [0.01, 0.3, 1.0, 2.0, 3.0] {
            let i = UnitQuaternion::from_axis_angle(&u, theta) * rest();
            let w = m.wrench(&shaft(i, Vector3::zeros()), 1e-3);
            let expected = -u.into_inner() * (k * theta);
            assert!((w.torque_world - expected).norm() < 1e-12, "{theta}: {w:?}");
            assert_eq!(w.force_world, Vector3::zeros());
            let e = m.stored_energy(&shaft(i, Vector3::zeros()));
            assert!((e - 0.5 * k * theta * theta).abs() < 1e-12, "{theta}: {e}");
        }
    }

    /// `dE/dθ = k θ = |M|`: the moment is the energy's gradient (central differences, h = 1e-6
    /// rad on a quadratic: rounding ~1e-10).
    #[test]
    fn the_moment_is_the_energy_gradient() {
        let k = 0.4;
        let m = moment(k, 0.0);
        let u = Unit::new_normalize(rest().cross(&Vector3::y()));
        let e = |t: f64| {
            m.stored_energy(&shaft(
                UnitQuaternion::from_axis_angle(&u, t) * rest(),
                Vector3::zeros(),
            ))
        };
        let (theta, h) = (0.8, 1e-6);
        let de = (e(theta + h) - e(theta - h)) / (2.0 * h);
        let i = UnitQuaternion::from_axis_angle(&u, theta) * rest();
        let torque = m.wrench(&shaft(i, Vector3::zeros()), 1e-3).torque_world;
        assert!(
            (de - torque.norm()).abs() < 1e-8,
            "{de} vs {}",
            torque.norm()
        );
        assert!((de - k * theta).abs() < 1e-8);
    }

    /// Damping `−c ω⊥`: at the rest direction, of ω = (1, 2, 3) only the part ⟂ to the axis.
    #[test]
    fn damping_resists_the_turning_rate_across_the_axis() {
        let c = 0.05;
        let m = moment(0.0, c);
        let r = rest().into_inner();
        let w = Vector3::new(1.0, 2.0, 3.0);
        let torque = m.wrench(&shaft(rest(), w), 1e-3).torque_world;
        let expected = -(w - r * w.dot(&r)) * c;
        assert!((torque - expected).norm() < 1e-15, "{torque:?}");
        assert!(torque.dot(&r).abs() < 1e-15);
        assert!(torque.dot(&w) < 0.0, "dissipative");
    }

    /// No state and nothing implicit.
    #[test]
    fn stateless_and_all_explicit() {
        let mut m = moment(0.5, 0.1);
        let i = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3) * rest();
        let s = shaft(i, Vector3::new(0.1, 0.0, 0.0));
        let before = m.wrench(&s, 1e-3);
        m.advance(&s, 1e-3);
        m.reset();
        assert_eq!(m.wrench(&s, 1e-3), before);
        assert_eq!(m.implicit_lateral(1e-3), ImplicitLateral::default());
    }

    proptest! {
        /// Restoring for any axis and rest direction: `|M| = k θ` with θ = acos(i·r), M along
        /// i × r (turning i towards r), and a small turn by it reduces the angle.
        #[test]
        fn the_moment_turns_the_axis_back(
            ix in -1.0f64..1.0, iy in -1.0f64..1.0, iz in -1.0f64..1.0,
            rx in -1.0f64..1.0, ry in -1.0f64..1.0, rz in -1.0f64..1.0,
            k in 0.01f64..2.0,
        ) {
            let (i, r) = (Vector3::new(ix, iy, iz), Vector3::new(rx, ry, rz));
            prop_assume!(i.norm() > 0.1 && r.norm() > 0.1);
            let (i, r) = (Unit::new_normalize(i), Unit::new_normalize(r));
            let cross = i.cross(&r);
            // Away from the two singular directions, where i × r has no direction.
            prop_assume!(cross.norm() > 1e-3);
            let theta = i.dot(&r).clamp(-1.0, 1.0).acos();
            let m = InclinationMoment { stiffness: k, damping: 0.0, rest_dir_world: r };
            let torque = m.wrench(&shaft(i, Vector3::zeros()), 1e-3).torque_world;
            prop_assert!((torque.norm() - k * theta).abs() < 1e-9 * (1.0 + k * theta));
            prop_assert!((torque - cross.normalize() * (k * theta)).norm() < 1e-9);
            let turned = UnitQuaternion::from_scaled_axis(torque * (1e-4 / k)) * i;
            prop_assert!(turned.angle(&r) < i.angle(&r));
        }
    }
}
