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
