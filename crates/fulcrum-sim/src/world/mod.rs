//! The world of a scene and its one step (ARCHITECTURE.md lists the stages with their files):
//! incision, hand, controller and virtual wall, body wall, physics, sensors, estimators.
//!
//! [`World::step`] advances one control period; [`crate::run::Runner`] is the one loop that
//! calls it.

use crate::agent::{
    HandAction, HandAgent, HandContext, HandFeedback, HandPhase, LiveStats, Perception,
};
use crate::agent::{HandError, StopReason};
use crate::arm::{Arm, ArmPose};
use crate::body_wall::{BodyWall, BodyWallWrench, ImplicitLateral, ShaftState};
use crate::controller::{Command, WristController};
use crate::fixtures::FixtureRenderer;
pub use crate::haptics::WallReport;
use crate::haptics::{VirtualWall, WallRenderer};
use crate::motion::IncisionMotion;
use crate::physics::{LoadOptions, PhysicsRobot};
use crate::robot::{KinematicChain, RobotError, read_urdf};
use crate::scene::{CompiledScene, Scene, SceneError};
use crate::sensors::JointSensors;
use crate::stages::{Stage, StageClock, StageTimes};
use fulcrum_estimation::{EstimatorBank, Sample};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

mod build;
mod step;

pub use build::WorldBuilder;

/// Why a world could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WorldError {
    /// The scene file.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The URDF itself.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// A scene field that names something in the URDF (a joint, the instrument link) or asks
    /// the robot for something it cannot do.
    #[error("{scene}: {field}")]
    SceneRobot {
        /// The scene file.
        scene: std::path::PathBuf,
        /// The scene field.
        field: &'static str,
        /// What the URDF side says.
        #[source]
        source: Box<RobotError>,
    },
    /// The hand: its recording, its socket, a subject's value.
    #[error(transparent)]
    Hand(#[from] HandError),
}

/// Inputs from outside the scene for one step ([`World::step_with`]); `None` leaves that part
/// to the scene.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInput {
    /// The hand's force on the handle (at the wrist point), N, world frame. Replaces the scene
    /// hand's for this step (that hand does not act); reported with phase `External`.
    pub hand_force_world: Option<Vector3<f64>>,
    /// The wrist target of the impedance controller, m, world frame, held still (zero target
    /// velocity). Replaces the scene's target for this step.
    pub wrist_target_world: Option<Point3<f64>>,
}

/// The truth at one step, for evaluation only (never seen by the estimators).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Wrist point, m.
    pub wrist_world: Point3<f64>,
    /// Instrument direction.
    pub dir_world: Unit<Vector3<f64>>,
    /// Instrument tip, m.
    pub tip_world: Point3<f64>,
    /// The incision, m.
    pub incision_world: Point3<f64>,
}

impl Truth {
    /// Signed insertion depth along the shaft, m: the length of instrument beyond the incision
    /// (≤ 0: the tip is above it; ≥ the instrument's length: the wrist is below it).
    pub fn insertion_depth(&self) -> f64 {
        (self.tip_world - self.incision_world).dot(&self.dir_world)
    }

    /// The shaft below the incision of an instrument of `length` m: from the point of its axis
    /// nearest the incision (the wrist or the tip when that is beyond either end) to the tip.
    pub fn shaft_below_incision(&self, length: f64) -> (Point3<f64>, Point3<f64>) {
        let above = (length - self.insertion_depth()).clamp(0.0, length);
        (
            self.wrist_world + self.dir_world.into_inner() * above,
            self.tip_world,
        )
    }
}

/// What one step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Step index (time = step · dt).
    pub step: u64,
    /// Time at the end of the step, s.
    pub t: f64,
    /// The truth after the step.
    pub truth: Truth,
    /// What the robot measured (NaN fields for a lost sample).
    pub sample: Sample,
    /// Force of the body wall on the instrument, N (last substep).
    pub body_wall_force_world: Vector3<f64>,
    /// Lateral deflection of the wall, m.
    pub body_wall_deflection: f64,
    /// [`Truth::insertion_depth`] after the step, m.
    pub insertion_depth: f64,
    /// Does the trocar hold the shaft? False once the instrument has left the body (then the
    /// body wall exerts nothing) until a re-insertion (`incision.reinsertion_radius`).
    pub inserted: bool,
    /// Speed of the true wrist and of the true tip over the step, m/s (the larger of the two;
    /// beyond [`DIVERGED_SPEED`] the simulation diverged).
    pub speed: f64,
    /// Height of the true wrist point above the skin plane at the incision
    /// (`incision.skin_normal`), m: at or below 0 the arm has entered the body
    /// ([`wrist_inside_body`]).
    pub wrist_above_skin: f64,
    /// Torques commanded on the actuated joints, N·m.
    pub torques: [f64; 3],
    /// Whether a torque limit clipped them.
    pub torque_limited: bool,
    /// The controller's wrist target, m (scenes with `controller.target`).
    pub target_world: Option<Point3<f64>>,
    /// What the hand did (scenes with an `[agent]`).
    pub hand: Option<HandReport>,
    /// The virtual wall (scenes with a `[virtual_wall]`).
    pub wall: Option<WallReport>,
}

/// Farther than this from the incision (m), the instrument has left any arm's reach: the physics
/// has blown up even if every number is still finite.
pub const DIVERGED_DISTANCE: f64 = 100.0;

/// How far the start pose the arm reaches may be from the one asked: the wrist point, m, and the
/// instrument's direction, rad (f32 physics reaches it to micrometres).
const START_TOLERANCE_M: f64 = 1e-3;
const START_TOLERANCE_RAD: f64 = 0.01;

/// Faster than this (m/s, the wrist or the tip over one step), the arm moves as no arm can: the
/// physics has blown up (a penalty contact too stiff for the time step shot the instrument
/// through at 229 m/s, finite all the way). A surgeon's hand moves an instrument at centimetres
/// to decimetres a second, a fast robot at a few metres.
pub const DIVERGED_SPEED: f64 = 20.0;

impl StepReport {
    /// The first quantity of the report that shows the simulation diverged: a non-finite truth,
    /// force or torque, a wrist beyond [`DIVERGED_DISTANCE`] from the incision, or a wrist or tip
    /// faster than [`DIVERGED_SPEED`]. (A NaN *measurement* is a lost sample, not a divergence.)
    pub fn divergence(&self) -> Option<&'static str> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let t = &self.truth;
        let checks: [(&'static str, bool); 7] = [
            // The forces first: a force that went NaN is the cause, the positions its effect.
            (
                "the hand force",
                self.hand.is_none_or(|h| finite(h.force_world.as_slice())),
            ),
            (
                "the body-wall force",
                finite(self.body_wall_force_world.as_slice())
                    && self.body_wall_deflection.is_finite(),
            ),
            ("the joint torques", finite(&self.torques)),
            (
                "the wrist position",
                finite(t.wrist_world.coords.as_slice()),
            ),
            ("the tip position", finite(t.tip_world.coords.as_slice())),
            (
                "the wrist's distance to the incision (beyond 100 m)",
                (t.wrist_world - t.incision_world).norm() <= DIVERGED_DISTANCE,
            ),
            (
                "the wrist's or the tip's speed (beyond 20 m/s)",
                self.speed <= DIVERGED_SPEED,
            ),
        ];
        checks.iter().find(|(_, ok)| !ok).map(|(what, _)| *what)
    }
}

/// The hand in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandReport {
    /// Force on the handle (the wrist point), N.
    pub force_world: Vector3<f64>,
    /// Phase of the task.
    pub phase: HandPhase,
    /// Set on the step the hand let go: the run is over.
    pub stop: Option<StopReason>,
    /// Where the hand wanted the handle, m (hands with a target).
    pub target_world: Option<Point3<f64>>,
}

impl HandReport {
    /// A force on the handle from outside the scene (a policy's action), for one step.
    pub(crate) fn external(force_world: Vector3<f64>) -> Self {
        Self {
            force_world,
            phase: HandPhase::External,
            stop: None,
            target_world: None,
        }
    }
}

/// The simulated world of a scene, in its parts: each is built by its scene section's
/// `build()` and does one stage of [`World::step`].
pub struct World {
    /// Kinematics and joint roles (from the URDF and `[robot]`).
    arm: Arm,
    /// The multibody in rapier, with the trocar joint.
    physics: PhysicsRobot,
    /// `[body_wall]`, or a model given to [`WorldBuilder::body_wall`].
    body_wall: Box<dyn BodyWall>,
    /// `[incision]`.
    incision: IncisionMotion,
    /// `[controller]`.
    controller: WristController,
    /// `[virtual_wall]`.
    wall: Option<WallRenderer>,
    /// `[[fixtures]]`, in file order.
    fixtures: Vec<FixtureRenderer>,
    /// `[agent]`.
    hand: Option<Box<dyn HandAgent>>,
    /// `[sensors]`.
    sensors: JointSensors,
    /// `[estimators]`.
    bank: EstimatorBank,
    /// Every noise source draws from it, in step order.
    rng: ChaCha8Rng,
    dt: f64,
    substeps: usize,
    step: u64,
    /// True joint angles after the last step, and their kinematics.
    q_true: Vec<f64>,
    pose_true: ArmPose,
    /// Measured joint angles after the last step (the start pose before the first sample), and
    /// their kinematics: what the controller works on.
    q_meas: Vec<f64>,
    pose_meas: ArmPose,
    last_force: Vector3<f64>,
    last_deflection: f64,
    /// Does the trocar hold the shaft (see [`StepReport::inserted`])?
    inserted: bool,
    /// `incision.reinsertion_radius`, m.
    reinsertion_radius: Option<f64>,
    /// `incision.skin_normal`, normalised.
    skin_normal_world: Unit<Vector3<f64>>,
    /// What the build found marginal (a spring close to its stability bound).
    warnings: Vec<String>,
    truth: Truth,
    /// Per-stage timers (off unless [`World::time_stages`]).
    clock: StageClock,
}

impl World {
    /// What the build found marginal, in words: a spring within reach of its stability bound
    /// ([`crate::stability`]). A command prints them before it runs.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The estimators in the loop.
    pub fn estimators(&self) -> &EstimatorBank {
        &self.bank
    }

    /// The arm (kinematics and roles).
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// World poses of the trocar joint's frames as the physics engine holds them after the
    /// last step: the one at the incision, and the one on the shaft (at the wrist point, x along
    /// the instrument).
    pub fn trocar_frames_world(&self) -> Option<(Isometry3<f64>, Isometry3<f64>)> {
        self.physics.trocar_frames_world()
    }

    /// World poses of every link of the chain (`arm().chain.links` order) at the true
    /// configuration after the last step.
    pub fn link_poses_world(&self) -> &[Isometry3<f64>] {
        self.pose_true.links_world()
    }

    /// The true angles of every movable joint after the last step (the start pose before the
    /// first), rad, in `q` order (`arm().chain.movable`; names from
    /// [`World::joint_names`]).
    pub fn joint_positions(&self) -> &[f64] {
        &self.q_true
    }

    /// The true velocities of every movable joint after the last step, rad/s, `q` order.
    pub fn joint_velocities(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.q_true.len()];
        self.physics.read_joint_velocities(&mut v);
        v
    }

    /// The URDF names of the movable joints, in `q` order.
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        let chain = &self.arm.chain;
        chain.movable.iter().map(|&k| chain.joints[k].name.as_str())
    }

    /// The control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The truth after the last step (the start pose before the first).
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// Velocity of the handle (the wrist point) after the last step, world frame, m/s: what a
    /// hand holding it feels.
    pub fn handle_velocity_world(&self) -> Vector3<f64> {
        let last = self.arm.chain.links.len() - 1;
        self.physics
            .link_velocity_at(last, &self.truth.wrist_world)
            .0
    }

    /// The body-wall state of the true instrument (kinematics `pose_true`) at time `t`.
    fn shaft_state(&self, t: f64) -> ShaftState {
        let wrist = self.pose_true.wrist_world();
        let dir = self.pose_true.dir_world();
        let incision = self.incision.position_world(t);
        let h = 1e-4;
        let incision_velocity =
            (self.incision.position_world(t + h) - self.incision.position_world(t - h)) / (2.0 * h);
        let depth = (incision - wrist).dot(&dir);
        let crossing = wrist + dir.into_inner() * depth;
        let last = self.arm.chain.links.len() - 1;
        let (v, w) = self.physics.link_velocity_at(last, &crossing);
        ShaftState {
            incision_world: incision,
            incision_velocity_world: incision_velocity,
            wrist_world: wrist,
            dir_world: dir,
            crossing_velocity_world: v,
            angular_velocity_world: w,
        }
    }

    /// Mechanical energy: kinetic + gravitational + stored in the body wall (nothing once the
    /// instrument is out) + stored in the fixtures' contacts with the instrument, J.
    pub fn energy(&self) -> f64 {
        let t = self.step as f64 * self.dt;
        let s = self.shaft_state(t);
        let stored = if self.inserted {
            self.body_wall.stored_energy(&s)
        } else {
            0.0
        };
        let tip = s.wrist_world + s.dir_world.into_inner() * self.arm.instrument_length;
        let contacts: f64 = self
            .fixtures
            .iter()
            .map(|f| f.contact_energy(&s.wrist_world, &tip))
            .sum();
        self.physics.kinetic_energy() + self.physics.potential_energy() + stored + contacts
    }

    /// May the instrument leave the body and come back (`incision.reinsertion_radius`)? If
    /// not, [`crate::run::Runner`] ends a run on the step it leaves.
    pub fn allows_reinsertion(&self) -> bool {
        self.reinsertion_radius.is_some()
    }

    /// Does the trocar hold the shaft after the last step (see [`StepReport::inserted`])?
    pub fn inserted(&self) -> bool {
        self.inserted
    }

    /// Whether the trocar holds the shaft in state `shaft` (after a physics substep). Leaving
    /// the body (the crossing point beyond either end of the shaft) lets go and clears the
    /// wall's state; with a re-insertion radius, a shaft crossing the incision within it is
    /// taken again.
    fn engage(&mut self, shaft: &ShaftState) {
        let length = self.arm.instrument_length;
        let through = through_incision(length - shaft.depth(), length);
        if self.inserted && !through {
            self.inserted = false;
            self.body_wall.reset();
        } else if !self.inserted
            && through
            && self
                .reinsertion_radius
                .is_some_and(|r| shaft.lateral_offset().norm() <= r)
        {
            self.inserted = true;
        }
    }

    /// The virtual wall, if the scene has one.
    pub fn virtual_wall(&self) -> Option<&VirtualWall> {
        self.wall.as_ref().map(WallRenderer::wall)
    }

    /// The `[[fixtures]]`, in file order, each with its last step's report.
    pub fn fixtures(&self) -> &[FixtureRenderer] {
        &self.fixtures
    }

    /// The force the actuated joints rendered at the wrist on the last step for the virtual
    /// wall and every fixture (what a hand holding the handle feels), N.
    pub fn last_haptic_force_world(&self) -> Vector3<f64> {
        let wall = self
            .wall
            .as_ref()
            .map_or_else(Vector3::zeros, WallRenderer::last_haptic_force_world);
        self.fixtures
            .iter()
            .fold(wall, |sum, f| sum + f.report().haptic_force_world)
    }

    /// What the live hand's stream delivered, for scenes with a live hand.
    pub fn live_stats(&self) -> Option<LiveStats> {
        self.hand
            .as_ref()
            .and_then(|a| a.device())
            .map(|d| d.stats())
    }

    /// The passivity observer's last step on the hand's coupling, for a hand with a device.
    pub fn coupling_step(&self) -> Option<crate::agent::live::CouplingStep> {
        self.hand
            .as_ref()
            .and_then(|a| a.device())
            .map(|d| d.coupling())
    }

    /// The address the live hand listens on (port 0 resolved to the bound port).
    pub fn live_address(&self) -> Option<std::net::SocketAddr> {
        self.hand.as_ref().and_then(|a| a.device()?.local_addr())
    }

    /// Is the hand's task over before the next step ([`HandAgent::finished_before`])?
    pub fn hand_finished(&self) -> bool {
        let t = self.step as f64 * self.dt;
        self.hand.as_ref().is_some_and(|a| a.finished_before(t))
    }

    /// Before the first step: is the hand still waiting for someone to take the handle
    /// ([`Device::waiting`](crate::agent::Device::waiting))? Polling it reads what has arrived.
    pub fn hand_waiting(&mut self) -> bool {
        self.hand
            .as_mut()
            .and_then(|a| a.device_mut())
            .is_some_and(|d| d.waiting())
    }

    /// The joint positions the controller last measured (`q` order), rad.
    pub fn measured_joint_positions(&self) -> &[f64] {
        &self.q_meas
    }

    /// Whether a hand drives the scene.
    pub fn has_hand(&self) -> bool {
        self.hand.is_some()
    }
}

/// Does a shaft of `length` m with `insertion_depth` m of it beyond the incision (see
/// [`Truth::insertion_depth`]) cross the wall there: is the point of its axis nearest the
/// incision strictly between the wrist and the tip? The world's trocar holds the shaft, and a
/// task scores it as in the body, only then.
pub fn through_incision(insertion_depth: f64, length: f64) -> bool {
    0.0 < insertion_depth && insertion_depth < length
}

/// Height of `point_world` above the patient's skin: the plane through `incision_world` of
/// outward normal `skin_normal_world` (`incision.skin_normal`), m. At or below 0 the point is
/// inside the body: for the wrist point, the instrument has tilted 90° or more about the
/// incision and the arm has entered the patient ([`wrist_inside_body`]).
pub fn height_above_skin(
    point_world: &Point3<f64>,
    incision_world: &Point3<f64>,
    skin_normal_world: &Unit<Vector3<f64>>,
) -> f64 {
    (point_world - incision_world).dot(skin_normal_world)
}

/// Is the wrist point, `wrist_above_skin` m above the skin ([`height_above_skin`]), inside the
/// body? The world's runs stop there ([`crate::run::StopCause::InsideBody`]) and a task ends
/// its episode as a failure, by this one rule.
pub fn wrist_inside_body(wrist_above_skin: f64) -> bool {
    !(wrist_above_skin > 0.0)
}
