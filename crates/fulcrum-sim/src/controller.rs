//! The wrist controller (step 3 of [`crate::world::World::step`]): Cartesian impedance of the
//! measured wrist point towards the scripted target (or damping alone when a hand moves the
//! robot), plus any extra wrist force (the virtual wall), plus gravity compensation, mapped to the
//! three actuated joints through the wrist Jacobian `τ = Jᵀ F − g(q̃)` and clamped to their limits.
//!
//! Everything here works on the *measured* joints: the controller never sees the truth.

use crate::arm::{Arm, ArmPose};
use crate::error::{Fields, SceneError};
use crate::haptics::joint_torques;
use crate::motion::WristCircle;
use crate::range::NonNegative;
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// `[controller]`: Cartesian impedance of the wrist point towards a scripted target, with
/// gravity compensation, through the actuated joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// Wrist stiffness, N/m (default: 1500).
    #[serde(default = "default_kp")]
    pub stiffness: NonNegative,
    /// Wrist damping, N·s/m (default: 60).
    #[serde(default = "default_kd")]
    pub damping: NonNegative,
    /// Compensate gravity (default: true).
    #[serde(default = "default_true")]
    pub gravity_compensation: bool,
    /// The scripted wrist target: the paper's circle (default: none — the robot is
    /// transparent, gravity compensated, and a hand moves it; `damping` then acts on the wrist
    /// velocity alone).
    #[serde(default)]
    pub target: Option<WristCircle>,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            stiffness: default_kp(),
            damping: default_kd(),
            gravity_compensation: true,
            target: None,
        }
    }
}

fn default_kp() -> NonNegative {
    NonNegative::of(1500.0)
}
fn default_kd() -> NonNegative {
    NonNegative::of(60.0)
}
fn default_true() -> bool {
    true
}

impl ControllerSection {
    /// Checks every value (`controller.…`).
    pub fn validate(&self, f: &Fields<'_>) -> Result<(), SceneError> {
        if let Some(target) = &self.target {
            // Named as a field of the target's table, said once (as incision.motion's are).
            target.validate().map_err(|e| match e {
                crate::motion::MotionError::Invalid {
                    field,
                    value,
                    requirement,
                } => f.bad(&format!("controller.target.{field}"), value, requirement),
            })?;
        }
        Ok(())
    }
}

/// The wrist controller and its state (the filtered wrist velocity).
#[derive(Debug, Clone)]
pub struct WristController {
    target: Option<WristCircle>,
    stiffness: f64,
    damping: f64,
    gravity_compensation: bool,
    gravity_world: Vector3<f64>,
    torque_limits: Vec<f64>,
    wrist_prev_world: Option<Point3<f64>>,
    wrist_velocity_world: Vector3<f64>,
    // Scratch, allocated once.
    gravity_tau: Vec<f64>,
}

/// What the controller commands for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Torques on the actuated joints, N·m.
    pub torques: [f64; 3],
    /// Whether a torque limit clipped them.
    pub torque_limited: bool,
}

impl ControllerSection {
    /// The controller for an arm with `dof` joints, in gravity `gravity_world`, with the actuated
    /// joints' `torque_limits` (N·m, scene order).
    pub fn build(
        &self,
        dof: usize,
        gravity_world: Vector3<f64>,
        torque_limits: Vec<f64>,
    ) -> WristController {
        WristController {
            target: self.target.clone(),
            stiffness: self.stiffness.get(),
            damping: self.damping.get(),
            gravity_compensation: self.gravity_compensation,
            gravity_world,
            torque_limits,
            wrist_prev_world: None,
            wrist_velocity_world: Vector3::zeros(),
            gravity_tau: vec![0.0; dof],
        }
    }
}

impl WristController {
    /// The impedance force on the measured wrist `wrist_meas_world` at time `t` (control period
    /// `dt`), and the target it pulls towards (`None` without a scripted target). With
    /// `target_override`, that point is the target (held still: zero target velocity) instead
    /// of the scripted one. Updates the wrist velocity estimate: encoder differences low-passed
    /// at ≈ 80 Hz (α = 0.4 at 1 kHz).
    pub fn impedance_force(
        &mut self,
        t: f64,
        dt: f64,
        wrist_meas_world: &Point3<f64>,
        target_override: Option<Point3<f64>>,
    ) -> (Vector3<f64>, Option<Point3<f64>>) {
        if let Some(prev) = self.wrist_prev_world {
            let raw = (wrist_meas_world - prev) / dt;
            self.wrist_velocity_world += (raw - self.wrist_velocity_world) * 0.4;
        }
        self.wrist_prev_world = Some(*wrist_meas_world);
        if let Some(target) = target_override {
            return (
                (target - wrist_meas_world) * self.stiffness
                    - self.wrist_velocity_world * self.damping,
                Some(target),
            );
        }
        match &self.target {
            Some(circle) => {
                let target = circle.position_world(t);
                let target_vel = (circle.position_world(t + 0.5 * dt)
                    - circle.position_world(t - 0.5 * dt))
                    / dt;
                (
                    (target - wrist_meas_world) * self.stiffness
                        + (target_vel - self.wrist_velocity_world) * self.damping,
                    Some(target),
                )
            }
            None => (-self.wrist_velocity_world * self.damping, None),
        }
    }

    /// Joint torques that exert `force_world` (N) at the wrist of the measured pose `pose_meas`,
    /// plus gravity compensation at that pose, clamped to the limits.
    pub fn torques(
        &mut self,
        arm: &Arm,
        pose_meas: &ArmPose,
        force_world: &Vector3<f64>,
    ) -> Command {
        let jac = arm.actuated_jacobian(pose_meas);
        if self.gravity_compensation {
            arm.gravity_torques(pose_meas, &self.gravity_world, &mut self.gravity_tau);
        } else {
            self.gravity_tau.fill(0.0);
        }
        let bias: [f64; 3] = std::array::from_fn(|c| -self.gravity_tau[arm.actuated[c]]);
        let (torques, torque_limited) =
            joint_torques(&jac, force_world, &bias, &self.torque_limits);
        Command {
            torques,
            torque_limited,
        }
    }
}
