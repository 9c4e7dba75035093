//! Seal friction along the shaft.

use super::{BodyWall, BodyWallWrench, Invalid, ShaftState};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Friction of the trocar seal along the shaft: Coulomb `F_c` plus viscous `b`, with a smooth
/// stick–slip transition `F_c·tanh(v/v_s)` when `stick_velocity` `v_s > 0` (a sign function
/// otherwise).
///
/// Scene: `[body_wall.axial_friction]` with `coulomb`, `viscous`, `stick_velocity`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxialFriction {
    /// Coulomb friction, N (literature: 0.25–3 N).
    pub coulomb: f64,
    /// Viscous friction, N·s/m (default: 0).
    #[serde(default)]
    pub viscous: f64,
    /// Velocity scale of the smooth transition, m/s (0: discontinuous sign; default: 0).
    #[serde(default)]
    pub stick_velocity: f64,
}

impl AxialFriction {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("coulomb", self.coulomb)?;
        Invalid::non_negative("viscous", self.viscous)?;
        Invalid::non_negative("stick_velocity", self.stick_velocity)
    }
}

impl BodyWall for AxialFriction {
    fn wrench(&self, s: &ShaftState, _dt: f64) -> BodyWallWrench {
        let v = s.axial_velocity();
        let coulomb = if self.stick_velocity > 0.0 {
            self.coulomb * (v / self.stick_velocity).tanh()
        } else if v != 0.0 {
            self.coulomb * v.signum()
        } else {
            0.0
        };
        BodyWallWrench {
            force_world: -s.dir_world.into_inner() * (coulomb + self.viscous * v),
            torque_world: Vector3::zeros(),
        }
    }
    fn stored_energy(&self, _s: &ShaftState) -> f64 {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body_wall::ImplicitLateral;
    use nalgebra::{Point3, Unit};
    use proptest::prelude::*;

    /// The inclined shaft of these tests.
    fn dir() -> Unit<Vector3<f64>> {
        Unit::new_normalize(Vector3::new(0.6, 0.0, -0.8))
    }

    /// The shaft along `dir()`, its crossing point `offset` from the incision, the crossing
    /// moving with `v` and the incision with `incision_v`.
    fn shaft(offset: Vector3<f64>, v: Vector3<f64>, incision_v: Vector3<f64>) -> ShaftState {
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: incision_v,
            wrist_world: Point3::from(offset) - dir().into_inner() * 0.2,
            dir_world: dir(),
            crossing_velocity_world: v,
            angular_velocity_world: Vector3::zeros(),
        }
    }

    const SEAL: AxialFriction = AxialFriction {
        coulomb: 1.5,
        viscous: 4.0,
        stick_velocity: 0.0,
    };

    /// `F = −(F_c sgn v + b v) i` with v the sliding velocity relative to the wall, inserting
    /// (v > 0) and withdrawing alike: at ±0.05 m/s, `∓(1.5 + 0.2) i`; the incision's own motion
    /// counts against the shaft's.
    #[test]
    fn coulomb_plus_viscous_along_the_shaft() {
        let i = dir().into_inner();
        for (v, incision_v, expected) in [
            (i * 0.05, Vector3::zeros(), -i * 1.7),
            (-i * 0.05, Vector3::zeros(), i * 1.7),
            // Shaft still, wall moving out along the axis: the shaft slides in relative to it.
            (Vector3::zeros(), -i * 0.05, -i * 1.7),
            // Both moving together: no sliding, no friction.
            (i * 0.05, i * 0.05, Vector3::zeros()),
        ] {
            let w = SEAL.wrench(&shaft(Vector3::zeros(), v, incision_v), 1e-3);
            assert!((w.force_world - expected).norm() < 1e-12, "{w:?}");
            assert_eq!(w.torque_world, Vector3::zeros());
        }
    }

    /// Nothing across the shaft: a lateral deflection or a lateral velocity gives no force.
    /// (The sharp seal is checked with a lateral velocity along y, whose axial part is exactly
    /// 0: with `stick_velocity = 0` the ~1e-17 m/s that rounding leaves of a velocity ⟂ to an
    /// inclined shaft already gets the full `F_c`. The smooth seal is checked there instead.)
    #[test]
    fn zero_across_the_shaft() {
        let across = Vector3::new(0.8, 0.0, 0.6);
        for (offset, v) in [
            (across * 0.003, Vector3::zeros()),
            (Vector3::y() * 0.002, Vector3::y() * 0.3),
        ] {
            let w = SEAL.wrench(&shaft(offset, v, Vector3::zeros()), 1e-3);
            assert!(w.force_world.norm() < 1e-15, "{w:?}");
        }
        let smooth = AxialFriction {
            stick_velocity: 0.01,
            ..SEAL
        };
        let w = smooth.wrench(
            &shaft(Vector3::zeros(), across * 0.2, Vector3::zeros()),
            1e-3,
        );
        assert!(w.force_world.norm() < 1e-12, "{w:?}");
    }

    /// Smooth stick–slip: `F_c tanh(v/v_s) + b v` — at v = v_s, `F_c tanh 1 + b v_s`; near 0
    /// the slope is `F_c/v_s + b` (central difference at 0, step 1e-6 v_s: truncation
    /// ~(1e-6)²/3 relative).
    #[test]
    fn smooth_transition_is_the_tanh_law() {
        let vs = 0.01;
        let m = AxialFriction {
            stick_velocity: vs,
            ..SEAL
        };
        let i = dir().into_inner();
        let along = |v: f64| {
            -m.wrench(&shaft(Vector3::zeros(), i * v, Vector3::zeros()), 1e-3)
                .force_world
                .dot(&i)
        };
        assert!((along(vs) - (1.5 * 1f64.tanh() + 4.0 * vs)).abs() < 1e-12);
        assert!((along(-vs) + (1.5 * 1f64.tanh() + 4.0 * vs)).abs() < 1e-12);
        assert!(along(0.0).abs() < 1e-18);
        let h = 1e-6 * vs;
        let slope = (along(h) - along(-h)) / (2.0 * h);
        assert!(
            (slope - (1.5 / vs + 4.0)).abs() < 1e-6 * (1.5 / vs),
            "{slope}"
        );
    }

    /// Purely dissipative and stateless: no energy, nothing implicit, and stepping or resetting
    /// changes nothing.
    #[test]
    fn no_energy_no_state_nothing_implicit() {
        let mut m = SEAL;
        let s = shaft(
            Vector3::y() * 0.001,
            dir().into_inner() * 0.1,
            Vector3::zeros(),
        );
        let before = m.wrench(&s, 1e-3);
        m.advance(&s, 1e-3);
        m.reset();
        assert_eq!(m.wrench(&s, 1e-3), before);
        assert!(m.stored_energy(&s).abs() < 1e-18);
        assert_eq!(m.implicit_lateral(1e-3), ImplicitLateral::default());
    }

    proptest! {
        /// For any velocities: the force is along the shaft, takes power (`F·v_rel ≤ 0`), and its
        /// size is `F_c |tanh(v/v_s)| + b |v|` (the sign function at v_s = 0).
        #[test]
        fn friction_dissipates_along_the_shaft(
            fc in 0.0f64..3.0, b in 0.0f64..20.0, vs in 0.0f64..0.05,
            vx in -0.3f64..0.3, vy in -0.3f64..0.3, vz in -0.3f64..0.3,
            wx in -0.3f64..0.3, wz in -0.3f64..0.3,
        ) {
            let m = AxialFriction { coulomb: fc, viscous: b, stick_velocity: vs };
            let (v, wall) = (Vector3::new(vx, vy, vz), Vector3::new(wx, 0.0, wz));
            let w = m.wrench(&shaft(Vector3::zeros(), v, wall), 1e-3).force_world;
            let i = dir().into_inner();
            let slide = (v - wall).dot(&i);
            prop_assert!(w.dot(&(v - wall)) <= 1e-15);
            prop_assert!((w - i * w.dot(&i)).norm() < 1e-12);
            let coulomb = if vs > 0.0 { (slide / vs).tanh().abs() } else if slide != 0.0 { 1.0 } else { 0.0 };
            prop_assert!((w.norm() - (fc * coulomb + b * slide.abs())).abs() < 1e-12);
        }
    }
}
