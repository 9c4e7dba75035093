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
