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
