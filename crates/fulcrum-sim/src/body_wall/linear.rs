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
