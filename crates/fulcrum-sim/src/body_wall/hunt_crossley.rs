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
