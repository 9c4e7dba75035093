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
use crate::scene::{Scene, SceneError};
use crate::sensors::JointSensors;
use crate::stages::{Stage, StageClock, StageTimes};
use fulcrum_estimation::{EstimatorBank, Sample};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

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

/// Builds a [`World`] from a scene, optionally with parts the scene schema does not describe.
pub struct WorldBuilder<'a> {
    scene: &'a Scene,
    scene_path: &'a Path,
    body_wall: Option<Box<dyn BodyWall>>,
    hand: Option<Box<dyn HandAgent>>,
}

impl<'a> WorldBuilder<'a> {
    /// Uses `model` as the body wall instead of the scene's `[body_wall]` section (which must
    /// still be valid). A model written in Rust runs in a full world this way without a scene
    /// variant; its [`BodyWall::implicit_lateral`] part goes to the trocar joint as for the
    /// built-in models.
    pub fn body_wall(mut self, model: Box<dyn BodyWall>) -> Self {
        self.body_wall = Some(model);
        self
    }

    /// Uses `agent` as the hand instead of the scene's `[agent]` (a hand written outside the
    /// scene schema, e.g. in Python). The start pose still follows the scene (`[start]`, or
    /// the scene's hand's gesture when it has one).
    pub fn hand(mut self, agent: Box<dyn HandAgent>) -> Self {
        self.hand = Some(agent);
        self
    }

    /// Builds the world.
    pub fn build(self) -> Result<World, WorldError> {
        World::build(self.scene, self.scene_path, self.body_wall, self.hand)
    }
}

/// The arm of a scene: the chain from the URDF with the scene's roles and base pose.
fn scene_arm(scene: &Scene, scene_path: &Path) -> Result<(Arm, std::path::PathBuf), WorldError> {
    let urdf = scene.urdf_path(scene_path);
    let robot = read_urdf(&urdf)?;
    let chain = KinematicChain::from_urdf(&robot, &urdf, &scene.robot.instrument_link)
        .map_err(in_scene(scene_path, "robot.instrument_link"))?;
    let r = &scene.robot;
    let [roll, pitch, yaw] = r.base_rpy_deg.map(f64::to_radians);
    let world_from_root = Isometry3::from_parts(
        Translation3::from(Vector3::from(r.base_position)),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    );
    let arm = Arm::new(
        chain,
        world_from_root,
        &r.actuated,
        &r.wrist,
        Vector3::from(r.instrument_axis),
        r.instrument_length.get(),
    )
    .map_err(in_scene(scene_path, "robot.actuated / robot.wrist"))?;
    if arm.actuated.len() != 3 {
        return Err(SceneError::Invalid {
            path: scene_path.to_owned(),
            field: "robot.actuated".into(),
            value: format!("{:?}", r.actuated),
            requirement: "three joints that place the wrist",
        }
        .into());
    }
    Ok((arm, urdf))
}

fn in_scene<'p>(
    scene_path: &'p Path,
    field: &'static str,
) -> impl Fn(RobotError) -> WorldError + 'p {
    move |source: RobotError| WorldError::SceneRobot {
        scene: scene_path.to_owned(),
        field,
        source: Box::new(source),
    }
}

/// Where the wrist starts: `[start] wrist_world`, the controller's target at t = 0, or with a
/// hand and a wall and no target, above the incision along the wall normal with the tip the
/// gesture's warm-up clearance above the wall.
fn start_wrist(
    scene: &Scene,
    scene_path: &Path,
    incision0: &Point3<f64>,
    wall: Option<&VirtualWall>,
) -> Result<Point3<f64>, SceneError> {
    let length = scene.robot.instrument_length.get();
    match (
        &scene.start.wrist_world,
        &scene.controller.target,
        &scene.agent,
        wall,
    ) {
        (Some(w), _, _, _) => Ok(Point3::from(*w)),
        (None, Some(target), _, _) => Ok(target.position_world(0.0)),
        (None, None, Some(agent), Some(wall)) => {
            let clearance = agent.warmup_clearance();
            let depth = (incision0 - wall.point_world).dot(&wall.normal_world);
            Ok(incision0 + wall.normal_world.into_inner() * (length - (depth - clearance)))
        }
        _ => Err(SceneError::Invalid {
            path: scene_path.to_owned(),
            field: "controller.target".into(),
            value: "none".into(),
            requirement: "given, or a [start] wrist_world, or an [agent] with a [virtual_wall]",
        }),
    }
}

/// The fields a start pose comes from, as its errors name them.
const START_FIELDS: &str = "start.wrist_world / controller.target.center / robot.base_position";

/// Where a world starts: the incision, the wrist and the instrument's direction at t = 0, the
/// skin's normal and the joints that put the arm there.
struct StartPose {
    incision0: Point3<f64>,
    wrist0: Point3<f64>,
    dir0: Unit<Vector3<f64>>,
    skin_normal_world: Unit<Vector3<f64>>,
    q0: Vec<f64>,
}

/// The start: the wrist on the target at t = 0 (or where `[start]` or the hand's gesture puts
/// it), the instrument through the incision, outside the body, within the URDF's joint limits.
fn start_pose(scene: &Scene, scene_path: &Path, arm: &Arm) -> Result<StartPose, WorldError> {
    let incision0 = scene.incision.motion.position_world(0.0);
    let wall_plane = scene.virtual_wall.as_ref().map(|w| w.wall(&incision0));
    let wrist0 = start_wrist(scene, scene_path, &incision0, wall_plane.as_ref())?;
    let dir0 = Unit::try_new(incision0 - wrist0, 1e-6).ok_or_else(|| SceneError::Invalid {
        path: scene_path.to_owned(),
        field: START_FIELDS.into(),
        value: format!(
            "a start wrist at [{:.4}, {:.4}, {:.4}] m",
            wrist0.x, wrist0.y, wrist0.z
        ),
        requirement: "a start point away from the incision",
    })?;
    let skin_normal_world = Unit::new_normalize(Vector3::from(scene.incision.skin_normal));
    let above = height_above_skin(&wrist0, &incision0, &skin_normal_world);
    if wrist_inside_body(above) {
        return Err(SceneError::Invalid {
            path: scene_path.to_owned(),
            field: format!("{START_FIELDS} / incision.skin_normal"),
            value: format!("a start wrist {:.3} mm above the skin", above * 1e3),
            requirement: "a start wrist outside the body: above the skin plane through the incision",
        }
        .into());
    }
    let q0 = start_configuration(scene, scene_path, arm, &wrist0, &dir0)?;
    // A start beyond the URDF's joint limits is not a pose of the arm: the limits would snap
    // it back on the first step at hundreds of m/s.
    for (d, &q) in q0.iter().enumerate() {
        let joint = &arm.chain.joints[arm.chain.movable[d]];
        let (lo, hi) = joint.limits;
        if !(q >= lo - 1e-9 && q <= hi + 1e-9) {
            return Err(SceneError::Invalid {
                path: scene_path.to_owned(),
                field: START_FIELDS.into(),
                value: format!(
                    "a start that needs joint {} at {:.1}°, beyond its limits [{:.1}°, {:.1}°] in the URDF",
                    joint.name,
                    q.to_degrees(),
                    lo.to_degrees(),
                    hi.to_degrees()
                ),
                requirement: "a start the arm reaches within its joint limits",
            }
            .into());
        }
    }
    Ok(StartPose {
        incision0,
        wrist0,
        dir0,
        skin_normal_world,
        q0,
    })
}

/// The pose the physics took at the start must be the one asked (within [`START_TOLERANCE_M`]
/// and [`START_TOLERANCE_RAD`]).
fn check_reached(
    scene_path: &Path,
    pose_true: &ArmPose,
    wrist0: &Point3<f64>,
    dir0: &Unit<Vector3<f64>>,
) -> Result<(), WorldError> {
    // The inverse kinematics found a pose; it must be the one asked: the wrist there, the
    // instrument along the line to the incision (a pose with the instrument turned away from
    // it ended its run at the first step, "pushed in 512 mm").
    let off = (pose_true.wrist_world() - wrist0).norm();
    let turned = pose_true.dir_world().dot(dir0).clamp(-1.0, 1.0).acos();
    if off > START_TOLERANCE_M || turned > START_TOLERANCE_RAD {
        return Err(SceneError::Invalid {
            path: scene_path.to_owned(),
            field: START_FIELDS.into(),
            value: format!(
                "a start the arm reaches {:.1} mm from the wrist asked, its instrument {:.1}° from the line to the incision",
                off * 1e3,
                turned.to_degrees()
            ),
            requirement: "a start the arm reaches with the instrument pointing at the incision",
        }
        .into());
    }
    Ok(())
}

/// The start configuration: the wrist at `wrist0`, the instrument along `dir0`, by IK from the
/// scene's guess.
fn start_configuration(
    scene: &Scene,
    scene_path: &Path,
    arm: &Arm,
    wrist0: &Point3<f64>,
    dir0: &Unit<Vector3<f64>>,
) -> Result<Vec<f64>, WorldError> {
    let mut guess = vec![0.0; arm.chain.dof()];
    for (name, default) in [("j_shoulder", -35.0f64), ("j_elbow", 70.0)] {
        if let Ok(k) = arm.chain.dof_index(name) {
            guess[k] = default.to_radians();
        }
    }
    for (name, deg) in &scene.start.guess_deg {
        let k = arm
            .chain
            .dof_index(name)
            .map_err(in_scene(scene_path, "start.guess_deg"))?;
        guess[k] = deg.to_radians();
    }
    arm.inverse_kinematics(&guess, wrist0, dir0)
        .map_err(in_scene(scene_path, START_FIELDS))
}

/// The rapier multibody of the arm at `q0`, with the URDF's (or the scene's) joint damping and
/// friction.
fn scene_physics(
    scene: &Scene,
    urdf: &Path,
    arm: &Arm,
    q0: &[f64],
) -> Result<PhysicsRobot, WorldError> {
    let r = &scene.robot;
    let mut damping = vec![0.0; arm.chain.dof()];
    for (d, slot) in damping.iter_mut().enumerate() {
        *slot = arm.chain.joints[arm.chain.movable[d]].damping;
    }
    if let Some(wd) = &r.wrist_damping {
        for (&d, &c) in arm.wrist.iter().zip(wd) {
            damping[d] = c.get();
        }
    }
    let mut friction: Vec<f64> = (0..arm.chain.dof())
        .map(|d| arm.chain.joints[arm.chain.movable[d]].friction)
        .collect();
    if let Some(wf) = &r.wrist_friction {
        for (&d, &f) in arm.wrist.iter().zip(wf) {
            friction[d] = f.get();
        }
    }
    Ok(PhysicsRobot::load(
        urdf,
        &arm.chain,
        &LoadOptions {
            world_from_root: arm.world_from_root,
            q0,
            damping: &damping,
            friction: &friction,
            dt: scene.dt.get() / scene.physics_substeps.get() as f64,
            gravity_world: Vector3::from(scene.gravity),
        },
    )?)
}

impl World {
    /// Builds the world of the scene at `scene_path`.
    pub fn from_file(scene_path: &Path) -> Result<Self, WorldError> {
        let scene = Scene::load(scene_path)?;
        Self::new(&scene, scene_path)
    }

    /// Builds the world of `scene` (paths resolved against `scene_path`'s folder).
    pub fn new(scene: &Scene, scene_path: &Path) -> Result<Self, WorldError> {
        Self::build(scene, scene_path, None, None)
    }

    /// A builder for the world of `scene`, to replace parts of it (e.g. the body wall).
    pub fn builder<'a>(scene: &'a Scene, scene_path: &'a Path) -> WorldBuilder<'a> {
        WorldBuilder {
            scene,
            scene_path,
            body_wall: None,
            hand: None,
        }
    }

    fn build(
        scene: &Scene,
        scene_path: &Path,
        body_wall: Option<Box<dyn BodyWall>>,
        hand: Option<Box<dyn HandAgent>>,
    ) -> Result<Self, WorldError> {
        scene.validate(scene_path)?;
        let (arm, urdf) = scene_arm(scene, scene_path)?;
        let torque_limits = match &scene.robot.torque_limits {
            Some(l) => l.iter().map(|v| v.get()).collect(),
            None => arm
                .actuated
                .iter()
                .map(|&d| arm.chain.joints[arm.chain.movable[d]].effort)
                .map(|e| if e > 0.0 { e } else { f64::INFINITY })
                .collect(),
        };
        let StartPose {
            incision0,
            wrist0,
            dir0,
            skin_normal_world,
            q0,
        } = start_pose(scene, scene_path, &arm)?;
        let mut physics = scene_physics(scene, &urdf, &arm, &q0)?;
        let body_wall = match body_wall {
            Some(model) => model,
            None => scene.body_wall.build(dir0),
        };
        // The trocar holds the shaft's line: through the wrist point (fixed on the instrument
        // link: every wrist axis passes through it) along the instrument axis.
        let last = arm.chain.links.len() - 1;
        let mut pose0 = ArmPose::default();
        arm.pose(&q0, &mut pose0);
        let wrist_link = pose0.links_world()[last].inverse() * pose0.wrist_world();
        physics.add_trocar(&incision0, last, &wrist_link, &arm.instrument_axis_link);
        let springs_said = crate::stability::check_springs(scene, scene_path, &arm, &pose0)?;
        let bank = scene.build_estimators(scene_path)?;
        let wall = match &scene.virtual_wall {
            Some(section) => Some(section.build(&incision0, &bank, scene_path)?),
            None => None,
        };
        let fixtures = scene
            .fixtures
            .iter()
            .enumerate()
            .map(|(k, f)| {
                f.build(
                    &incision0,
                    &bank,
                    scene.robot.instrument_radius.get(),
                    scene_path,
                    k,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut warnings = springs_said;
        warnings.extend(crate::stability::check_shaft_queries(
            scene_path,
            &fixtures,
            &wrist0,
            &dir0,
            &arm,
            scene.robot.instrument_radius.get(),
        )?);
        let hand = match (hand, &scene.agent) {
            (Some(given), _) => Some(given),
            (None, Some(agent)) => Some(agent.build(&HandContext {
                scene_path,
                wall: wall.as_ref().map(WallRenderer::wall),
                fixtures: &fixtures,
                incision0_world: incision0,
                instrument_length: arm.instrument_length,
                dt: scene.dt.get(),
                seed: scene.seed,
            })?),
            (None, None) => None,
        };
        let controller =
            scene
                .controller
                .build(arm.chain.dof(), Vector3::from(scene.gravity), torque_limits);
        let truth = Truth {
            wrist_world: wrist0,
            dir_world: dir0,
            tip_world: wrist0 + dir0.into_inner() * arm.instrument_length,
            incision_world: incision0,
        };
        // The true joints as the physics holds them (rapier is f32), and their kinematics.
        let mut q_true = q0.clone();
        physics.read_joint_positions(&mut q_true);
        let mut pose_true = ArmPose::default();
        arm.pose(&q_true, &mut pose_true);
        check_reached(scene_path, &pose_true, &wrist0, &dir0)?;
        // Before the first sample the controller sees the start pose.
        let mut pose_meas = ArmPose::default();
        arm.pose(&q0, &mut pose_meas);
        Ok(Self {
            body_wall,
            incision: scene.incision.motion.clone(),
            controller,
            wall,
            fixtures,
            hand,
            truth,
            sensors: scene.sensors.build(),
            bank,
            rng: ChaCha8Rng::seed_from_u64(scene.seed),
            dt: scene.dt.get(),
            substeps: scene.physics_substeps.get(),
            step: 0,
            q_true,
            pose_true,
            q_meas: q0,
            pose_meas,
            last_force: Vector3::zeros(),
            last_deflection: 0.0,
            // The start pose puts the shaft's axis through the incision; a start beyond the
            // instrument's reach starts out of the body.
            inserted: through_incision(truth.insertion_depth(), arm.instrument_length),
            reinsertion_radius: scene.incision.reinsertion_radius.map(|r| r.get()),
            skin_normal_world,
            warnings,
            clock: StageClock::default(),
            arm,
            physics,
        })
    }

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

    /// One control period: the stages of ARCHITECTURE.md in order.
    pub fn step(&mut self) -> StepReport {
        self.step_with(&StepInput::default())
    }

    /// One control period with inputs from outside the scene (a policy's action): the hand's
    /// force or the wrist target, for this step only.
    pub fn step_with(&mut self, input: &StepInput) -> StepReport {
        self.clock.start();
        let t0 = self.step as f64 * self.dt;
        let t1 = (self.step + 1) as f64 * self.dt;
        // 1–2. The hand, on what it perceives of the state at t0 (the incision moves with t).
        let hand = match input.hand_force_world {
            Some(force_world) => Some(HandReport {
                force_world,
                phase: HandPhase::External,
                stop: None,
                target_world: None,
            }),
            None => self.hand_acts(t0),
        };
        self.clock.lap(Stage::Hand);
        // 3. The controller on the measured joints; the virtual wall at the selected tip.
        let (command, target, mut wall) = self.control(t0, input.wrist_target_world);
        self.clock.lap(Stage::Controller);
        // 4–5. The body wall and the physics.
        let (wrist_before, dir_before) = (self.pose_true.wrist_world(), self.pose_true.dir_world());
        let hand_force = hand.map_or_else(Vector3::zeros, |h| h.force_world);
        self.integrate(t0, &command, &hand_force);
        self.step += 1;
        // 6. What the robot measures.
        let sample = self.sense(t1);
        self.clock.lap(Stage::Sensors);
        // 7. The estimators.
        let _ = self.bank.update(&sample);
        self.clock.lap(Stage::Estimators);
        // 8. The report.
        self.truth = Truth {
            wrist_world: self.pose_true.wrist_world(),
            dir_world: self.pose_true.dir_world(),
            tip_world: self.pose_true.wrist_world()
                + self.pose_true.dir_world().into_inner() * self.arm.instrument_length,
            incision_world: self.incision.position_world(t1),
        };
        if let (Some(w), Some(renderer)) = (wall.as_mut(), self.wall.as_ref()) {
            renderer.finish(w, &self.truth.tip_world);
        }
        let shaft = self.truth.shaft_below_incision(self.arm.instrument_length);
        for f in &mut self.fixtures {
            f.finish(&self.truth.tip_world, &shaft);
        }
        if self.hand.as_ref().is_some_and(|h| h.wants_feedback())
            && let Some(h) = &hand
        {
            let state = self.feedback(t1, h, wall.as_ref());
            if let Some(agent) = self.hand.as_mut() {
                agent.feedback(&state);
            }
        }
        let report = StepReport {
            step: self.step,
            t: t1,
            truth: self.truth,
            sample,
            body_wall_force_world: self.last_force,
            body_wall_deflection: self.last_deflection,
            insertion_depth: self.truth.insertion_depth(),
            inserted: self.inserted,
            // From the physics' own pose before the step (the truth built for the start is the
            // pose asked for, which an unreachable start does not reach).
            speed: ((self.truth.wrist_world - wrist_before).norm()).max(
                (self.truth.tip_world
                    - (wrist_before + dir_before.into_inner() * self.arm.instrument_length))
                    .norm(),
            ) / self.dt,
            wrist_above_skin: height_above_skin(
                &self.truth.wrist_world,
                &self.truth.incision_world,
                &self.skin_normal_world,
            ),
            torques: command.torques,
            torque_limited: command.torque_limited,
            target_world: target,
            hand,
            wall,
        };
        self.clock.lap(Stage::Report);
        self.clock.step_done();
        report
    }

    /// Starts (`true`) or stops the per-stage timers of [`World::step`]; what they timed is
    /// kept until [`World::reset_stage_times`]. Timing changes no number the step computes.
    pub fn time_stages(&mut self, on: bool) {
        self.clock.set(on);
    }

    /// What the per-stage timers measured since they were last reset.
    pub fn stage_times(&self) -> &StageTimes {
        self.clock.times()
    }

    /// Forgets what the per-stage timers measured.
    pub fn reset_stage_times(&mut self) {
        self.clock.reset();
    }

    /// What a hand with a device is told after the step that ended at `t1`.
    fn feedback(&self, t1: f64, hand: &HandReport, wall: Option<&WallReport>) -> HandFeedback {
        let at = self
            .wall
            .as_ref()
            .map(WallRenderer::render_at)
            .or_else(|| self.fixtures.first().map(FixtureRenderer::render_at));
        HandFeedback {
            t: t1,
            handle_world: self.truth.wrist_world,
            handle_velocity_world: self.handle_velocity_world(),
            haptic_force_world: self.last_haptic_force_world(),
            tip_estimate_world: at.and_then(|a| a.tip(&self.bank)),
            tip_true_world: self.truth.tip_world,
            fulcrum_estimate_world: at.and_then(|a| a.fulcrum(&self.bank)),
            wall_penetration_true: wall.map(|w| w.true_penetration).filter(|p| p.is_finite()),
            phase: hand.phase,
            stop: hand.stop,
        }
    }

    /// Stage 2: the hand acts on what it perceives at `t0`.
    fn hand_acts(&mut self, t0: f64) -> Option<HandReport> {
        self.hand.as_ref()?;
        let v = self.handle_velocity_world();
        let haptic_force_world = self.last_haptic_force_world();
        let agent = self.hand.as_mut()?;
        let action: HandAction = agent.act(&Perception {
            t: t0,
            handle_world: self.truth.wrist_world,
            handle_velocity_world: v,
            incision_world: self.incision.position_world(t0),
            haptic_force_world,
            tip_world: self.truth.tip_world,
        });
        Some(HandReport {
            force_world: action.force_world,
            phase: action.phase,
            stop: action.stop,
            target_world: agent.target_world(),
        })
    }

    /// Stage 3: impedance towards the target (or damping alone when a hand moves the robot),
    /// the virtual wall at the selected tip estimate, gravity; all on the measured joints.
    fn control(
        &mut self,
        t0: f64,
        target_override: Option<Point3<f64>>,
    ) -> (Command, Option<Point3<f64>>, Option<WallReport>) {
        let wrist_meas = self.pose_meas.wrist_world();
        let (mut force, target) =
            self.controller
                .impedance_force(t0, self.dt, &wrist_meas, target_override);
        let wall = self.wall.as_mut().map(|renderer| {
            renderer.render(&self.bank, &wrist_meas, self.arm.instrument_length, self.dt)
        });
        if let Some(w) = &wall {
            force += w.haptic_force_world;
        }
        for f in &mut self.fixtures {
            force += f.render(&self.bank, &wrist_meas, self.arm.instrument_length, self.dt);
        }
        let command = self.controller.torques(&self.arm, &self.pose_meas, &force);
        (command, target, wall)
    }

    /// Stages 4–5: physics substeps, the body wall recomputed on each; the motors act about the
    /// true joint axes. Leaves `q_true` and `pose_true` at the state after the step.
    fn integrate(&mut self, t0: f64, command: &Command, hand_force: &Vector3<f64>) {
        let last = self.arm.chain.links.len() - 1;
        let axes: [Vector3<f64>; 3] = std::array::from_fn(|c| {
            self.arm
                .joint_axis_world(self.arm.actuated[c], &self.pose_true)
        });
        let sub_dt = self.dt / self.substeps as f64;
        for s in 0..self.substeps {
            let t = t0 + s as f64 * sub_dt;
            let shaft = self.shaft_state(t);
            self.clock.lap(Stage::Incision);
            // Out of the body the wall holds nothing: no force, and the joint's spring is zero.
            // (Whether it is in was decided at the end of the last substep, `engage` below, or
            // at the start pose.)
            let (wrench, implicit) = if self.inserted {
                (
                    self.body_wall.wrench(&shaft, sub_dt),
                    // The linear lateral part is integrated implicitly by the trocar joint; only
                    // the rest of the model's force is applied explicitly. The joint takes the
                    // part the model declares now (a nonlinear model declares its tangent at the
                    // last deflection).
                    self.body_wall.implicit_lateral(sub_dt),
                )
            } else {
                (BodyWallWrench::default(), ImplicitLateral::default())
            };
            let explicit = wrench.force_world - implicit.force(&shaft);
            self.clock.lap(Stage::BodyWall);
            self.physics.update_trocar(
                &self.incision.position_world(t + sub_dt),
                &shaft.dir_world,
                &implicit,
            );
            self.clock.lap(Stage::Trocar);
            self.physics.clear_forces();
            for (c, axis) in axes.iter().enumerate() {
                self.physics
                    .apply_joint_torque(self.arm.actuated[c], axis, command.torques[c]);
            }
            self.physics
                .apply_force_at_point(last, &explicit, &shaft.crossing_world());
            self.physics.apply_torque(last, &wrench.torque_world);
            // The hand holds the handle at the wrist point: no torque on the passive wrist.
            self.physics
                .apply_force_at_point(last, hand_force, &shaft.wrist_world);
            // Fixtures with a collider touch the true instrument.
            if self.fixtures.iter().any(FixtureRenderer::has_collider) {
                let tip =
                    shaft.wrist_world + shaft.dir_world.into_inner() * self.arm.instrument_length;
                for f in &mut self.fixtures {
                    if let Some((force, at)) = f.touch(&shaft.wrist_world, &tip, sub_dt) {
                        self.physics.apply_force_at_point(last, &force, &at);
                    }
                }
            }
            self.last_force = wrench.force_world;
            self.last_deflection = if self.inserted {
                shaft.lateral_offset().norm()
            } else {
                0.0
            };
            self.physics.step();
            self.clock.lap(Stage::Physics);
            // The true kinematics after the substep: computed once, used by the model's
            // state update, the next substep, the sensors and the report.
            self.physics.read_joint_positions(&mut self.q_true);
            self.arm.pose(&self.q_true, &mut self.pose_true);
            self.clock.lap(Stage::Kinematics);
            let after = self.shaft_state(t + sub_dt);
            self.clock.lap(Stage::Incision);
            if self.inserted {
                self.body_wall.advance(&after, sub_dt);
            }
            // Whether the trocar holds the shaft from here: the next substep and the report.
            self.engage(&after);
            self.clock.lap(Stage::BodyWall);
        }
    }

    /// Stage 6: the joint sensors read the true joints; `p~`, `i~` through the URDF kinematics
    /// of the measured joints (kept for the next step's controller).
    fn sense(&mut self, t1: f64) -> Sample {
        let ok = self.sensors.read(
            &self.q_true,
            &self.arm.actuated,
            &self.arm.wrist,
            &mut self.rng,
            &mut self.q_meas,
        );
        self.arm.pose(&self.q_meas, &mut self.pose_meas);
        if ok {
            Sample {
                t: t1,
                p_world: self.pose_meas.wrist_world().coords,
                dir_world: self.pose_meas.dir_world().into_inner(),
            }
        } else {
            Sample::missing(t1)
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
        self.hand.as_ref().and_then(|a| a.live_stats())
    }

    /// The address the live hand listens on (port 0 resolved to the bound port).
    pub fn live_address(&self) -> Option<std::net::SocketAddr> {
        self.hand.as_ref().and_then(|a| a.local_addr())
    }

    /// Is the hand's task over before the next step ([`HandAgent::finished_before`])?
    pub fn hand_finished(&self) -> bool {
        let t = self.step as f64 * self.dt;
        self.hand.as_ref().is_some_and(|a| a.finished_before(t))
    }

    /// Before the first step: is the hand still waiting for someone to take the handle
    /// ([`HandAgent::waiting`])? Polling it reads what has arrived.
    pub fn hand_waiting(&mut self) -> bool {
        self.hand.as_mut().is_some_and(|a| a.waiting())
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
