//! The standard linear solid (Zener) lateral wall.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState};
use super::{FitParameter, FitSpec, LateralModel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Standard linear solid (Zener): a spring `k∞` in parallel with a Maxwell arm (spring `k₁` in
/// series with a damper, relaxation time τ). Its force relaxes from `(k∞ + k₁) δ` to `k∞ δ`
/// after a step. The Maxwell arm's force is integrated exactly for a velocity constant over `dt`.
///
/// Scene: `lateral = { kind = "standard-linear-solid", stiffness_equilibrium = 1000.0,
/// stiffness_maxwell = 2000.0, relaxation_time = 0.2 }`; it starts relaxed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StandardLinearSolid {
    /// Equilibrium stiffness k∞, N/m.
    pub stiffness_equilibrium: f64,
    /// Maxwell arm stiffness k₁, N/m.
    pub stiffness_maxwell: f64,
    /// Relaxation time τ = c₁/k₁, s.
    pub relaxation_time: f64,
    #[serde(skip)]
    maxwell_force: Vector3<f64>,
}

impl StandardLinearSolid {
    /// A relaxed solid.
    pub fn new(stiffness_equilibrium: f64, stiffness_maxwell: f64, relaxation_time: f64) -> Self {
        Self {
            stiffness_equilibrium,
            stiffness_maxwell,
            relaxation_time,
            maxwell_force: Vector3::zeros(),
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness_equilibrium", self.stiffness_equilibrium)?;
        Invalid::non_negative("stiffness_maxwell", self.stiffness_maxwell)?;
        Invalid::positive("relaxation_time", self.relaxation_time)
    }
}

impl StandardLinearSolid {
    /// How `fulcrum fit-wall` fits it: every parameter positive (logs); from half the secant
    /// stiffness in each spring and a tenth of the record as the relaxation time.
    pub const FIT: FitSpec<LateralModel> = FitSpec {
        parameters: &[
            FitParameter::log("stiffness_equilibrium", "N/m"),
            FitParameter::log("stiffness_maxwell", "N/m"),
            FitParameter::log("relaxation_time", "s"),
        ],
        start: |r| {
            vec![
                (0.5 * r.secant_stiffness).ln(),
                (0.5 * r.secant_stiffness).ln(),
                (r.span / 10.0).ln(),
            ]
        },
        model: |p| LateralModel::StandardLinearSolid(StandardLinearSolid::new(p[0], p[1], p[2])),
    };
}

impl BodyWall for StandardLinearSolid {
    /// The equilibrium spring is implicit, and so is the Maxwell arm's response to this step's
    /// velocity: over a step `F₁ ← e^{−dt/τ} F₁ + k₁ τ (1 − e^{−dt/τ}) v` is a damper of
    /// `c = k₁ τ (1 − e^{−dt/τ})` on top of the decaying memory `e^{−dt/τ} F₁` (explicit).
    fn implicit_lateral(&self, dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self.stiffness_equilibrium,
            damping: self.maxwell_gain(dt),
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, dt: f64) -> BodyWallWrench {
        // The Maxwell force at the end of the step, predicted with the velocity at its start.
        let decay = (-dt / self.relaxation_time).exp();
        let f1 = self.maxwell_force * decay + s.lateral_velocity() * self.maxwell_gain(dt);
        BodyWallWrench {
            force_world: -s.lateral_offset() * self.stiffness_equilibrium - f1,
            torque_world: Vector3::zeros(),
        }
    }
    fn advance(&mut self, s: &ShaftState, dt: f64) {
        // dF₁/dt = k₁ v − F₁/τ  ⇒  F₁(t+dt) = e^{−dt/τ} F₁ + k₁ τ (1 − e^{−dt/τ}) v, with the
        // velocity the step produced.
        let decay = (-dt / self.relaxation_time).exp();
        self.maxwell_force =
            self.maxwell_force * decay + s.lateral_velocity() * self.maxwell_gain(dt);
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let arm = if self.stiffness_maxwell > 0.0 {
            0.5 * self.maxwell_force.norm_squared() / self.stiffness_maxwell
        } else {
            0.0
        };
        0.5 * self.stiffness_equilibrium * s.lateral_offset().norm_squared() + arm
    }
    fn reset(&mut self) {
        self.maxwell_force = Vector3::zeros();
    }
}

impl StandardLinearSolid {
    /// `k₁ τ (1 − e^{−dt/τ})`: the Maxwell arm's force per unit velocity over a step.
    fn maxwell_gain(&self, dt: f64) -> f64 {
        -self.stiffness_maxwell * self.relaxation_time * (-dt / self.relaxation_time).exp_m1()
    }
}
