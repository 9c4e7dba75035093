//! The one loop (DESIGN.md): incision, hand, controller and virtual wall, body wall, physics,
//! sensors, estimators.

use crate::agent::{
    Gesture, HandAction, HandAgent, HandPhase, Impedance, LiveHand, LiveStats, Perception,
    ReplayError, ReplayHand, ScriptedHand, StopReason,
};
use crate::arm::{Arm, FkScratch};
use crate::body_wall::{BodyWall, ShaftState};
use crate::haptics::{VirtualWall, joint_torques, wrist_force_through_lever};
use crate::motion::{IncisionMotion, WristCircle};
use crate::physics::{LoadOptions, PhysicsRobot};
use crate::robot::{KinematicChain, RobotError, read_urdf};
use crate::scene::{AgentSection, Scene, SceneError};
use crate::sensors::JointSensors;
use fulcrum_estimation::{EstimatorBank, Sample, TipSelector};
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
    /// The hand's recording.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The live hand's socket.
    #[error("{scene}: agent.address = {address:?}: {message}")]
    Live {
        /// The scene file.
        scene: std::path::PathBuf,
        /// The address.
        address: String,
        /// What the socket said.
        message: String,
    },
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

/// The virtual wall in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallReport {
    /// Penetration of the true tip after the step, m (positive inside the wall).
    pub true_penetration: f64,
    /// Penetration of the tip estimate the wall was rendered at, m (`None` before it exists).
    pub estimated_penetration: Option<f64>,
    /// Force rendered on the (estimated) tip, N.
    pub tip_force_world: Vector3<f64>,
    /// The same through the lever: the force the actuated joints exert at the wrist, N.
    pub haptic_force_world: Vector3<f64>,
}

/// The wall controller's state.
struct WallController {
    wall: VirtualWall,
    tip: TipSelector,
    lever: usize,
    min_lever_arm: f64,
    prev_depth: Option<f64>,
}

/// The simulated world of a scene.
pub struct World {
    arm: Arm,
    physics: PhysicsRobot,
    body_wall: Box<dyn BodyWall>,
    incision: IncisionMotion,
    target: Option<WristCircle>,
    wall: Option<WallController>,
    agent: Option<Box<dyn HandAgent>>,
    sensors: JointSensors,
    bank: EstimatorBank,
    rng: ChaCha8Rng,
    dt: f64,
    substeps: usize,
    kp: f64,
    kd: f64,
    gravity_compensation: bool,
    gravity_world: Vector3<f64>,
    torque_limits: Vec<f64>,
    step: u64,
    // Scratch, allocated once.
    q_true: Vec<f64>,
    q_meas: Vec<f64>,
    gravity_tau: Vec<f64>,
    fk: FkScratch,
    wrist_meas_prev: Option<Point3<f64>>,
    wrist_vel_filtered: Vector3<f64>,
    last_force: Vector3<f64>,
    last_deflection: f64,
    last_haptic_force: Vector3<f64>,
    truth: Truth,
}

impl World {
    /// Builds the world of the scene at `scene_path`.
    pub fn from_file(scene_path: &Path) -> Result<Self, WorldError> {
        let scene = Scene::load(scene_path)?;
        Self::new(&scene, scene_path)
    }

    /// Builds the world of `scene` (paths resolved against `scene_path`'s folder).
    pub fn new(scene: &Scene, scene_path: &Path) -> Result<Self, WorldError> {
        scene.validate(scene_path)?;
        let urdf = scene.urdf_path(scene_path);
        let robot = read_urdf(&urdf)?;
        let in_scene = |field: &'static str| {
            move |source: RobotError| WorldError::SceneRobot {
                scene: scene_path.to_owned(),
                field,
                source: Box::new(source),
            }
        };
        let chain = KinematicChain::from_urdf(&robot, &urdf, &scene.robot.instrument_link)
            .map_err(in_scene("robot.instrument_link"))?;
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
            r.instrument_length,
        )
        .map_err(in_scene("robot.actuated / robot.wrist"))?;
        if arm.actuated.len() != 3 {
            return Err(SceneError::Invalid {
                path: scene_path.to_owned(),
                field: "robot.actuated".into(),
                value: format!("{:?}", r.actuated),
                requirement: "three joints that place the wrist",
            }
            .into());
        }
        let torque_limits = match &r.torque_limits {
            Some(l) => l.clone(),
            None => arm
                .actuated
                .iter()
                .map(|&d| arm.chain.joints[arm.chain.movable[d]].effort)
                .map(|e| if e > 0.0 { e } else { f64::INFINITY })
                .collect(),
        };
        // Start: the wrist on the target at t = 0 (or where [start] or the hand's gesture puts
        // it), the instrument through the incision.
        let incision0 = scene.incision.motion.position_world(0.0);
        let wall = scene.virtual_wall.as_ref().map(|w| {
            let normal = Unit::new_normalize(Vector3::from(w.normal));
            VirtualWall {
                point_world: incision0 - normal.into_inner() * w.depth_below_incision,
                normal_world: normal,
                stiffness: w.stiffness,
                damping: w.damping,
            }
        });
        let length = r.instrument_length;
        let wrist0 = match (
            &scene.start.wrist_world,
            &scene.controller.target,
            &scene.agent,
            &wall,
        ) {
            (Some(w), _, _, _) => Point3::from(*w),
            (None, Some(target), _, _) => target.position_world(0.0),
            (None, None, Some(agent), Some(wall)) => {
                let clearance = match agent {
                    AgentSection::Scripted { gesture, .. } => gesture.warmup_clearance,
                    _ => Gesture::default().warmup_clearance,
                };
                let depth = (incision0 - wall.point_world).dot(&wall.normal_world);
                incision0 + wall.normal_world.into_inner() * (length - (depth - clearance))
            }
            _ => {
                return Err(SceneError::Invalid {
                    path: scene_path.to_owned(),
                    field: "controller.target".into(),
                    value: "none".into(),
                    requirement: "given, or a [start] wrist_world, or an [agent] with a [virtual_wall]",
                }
                .into());
            }
        };
        let dir0 = Unit::try_new(incision0 - wrist0, 1e-6).ok_or_else(|| SceneError::Invalid {
            path: scene_path.to_owned(),
            field: "start.wrist_world / controller.target".into(),
            value: format!("{wrist0:?}"),
            requirement: "a start point away from the incision",
        })?;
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
                .map_err(in_scene("start.guess_deg"))?;
            guess[k] = deg.to_radians();
        }
        let q0 = arm
            .inverse_kinematics(&guess, &wrist0, &dir0)
            .map_err(in_scene("controller.target"))?;
        let mut damping = vec![0.0; arm.chain.dof()];
        for (d, slot) in damping.iter_mut().enumerate() {
            *slot = arm.chain.joints[arm.chain.movable[d]].damping;
        }
        if let Some(wd) = &r.wrist_damping {
            for (&d, &c) in arm.wrist.iter().zip(wd) {
                damping[d] = c;
            }
        }
        let mut friction: Vec<f64> = (0..arm.chain.dof())
            .map(|d| arm.chain.joints[arm.chain.movable[d]].friction)
            .collect();
        if let Some(wf) = &r.wrist_friction {
            for (&d, &f) in arm.wrist.iter().zip(wf) {
                friction[d] = f;
            }
        }
        let gravity_world = Vector3::from(scene.gravity);
        let physics = PhysicsRobot::load(
            &urdf,
            &arm.chain,
            &LoadOptions {
                world_from_root,
                q0: &q0,
                damping: &damping,
                friction: &friction,
                dt: scene.dt / scene.physics_substeps as f64,
                gravity_world,
            },
        )?;
        let s = &scene.sensors;
        let n = arm.chain.dof();
        let body_wall = scene.body_wall.build(dir0);
        let mut physics = physics;
        let implicit = body_wall.implicit_lateral(scene.dt / scene.physics_substeps as f64);
        physics.add_trocar(
            &incision0,
            arm.chain.links.len() - 1,
            implicit.stiffness,
            implicit.damping,
        );
        let bank = scene.estimators.build().map_err(|e| SceneError::Invalid {
            path: scene_path.to_owned(),
            field: format!("estimators.{}", e.section),
            value: e.source.to_string(),
            requirement: "valid estimator parameters",
        })?;
        let wall = match (wall, &scene.virtual_wall) {
            (Some(wall), Some(section)) => {
                let unknown = |field: &str, value: &str| SceneError::Invalid {
                    path: scene_path.to_owned(),
                    field: format!("virtual_wall.{field}"),
                    value: format!("{value:?}"),
                    requirement: "a tip label of the estimator bank (raw, filtered, or an estimator's label, e.g. ekf+refined)",
                };
                let tip = bank
                    .tip_selector(&section.tip)
                    .ok_or_else(|| unknown("tip", &section.tip))?;
                let lever = bank
                    .outputs()
                    .iter()
                    .position(|o| o.label == section.lever_fulcrum)
                    .ok_or_else(|| unknown("lever_fulcrum", &section.lever_fulcrum))?;
                Some(WallController {
                    wall,
                    tip,
                    lever,
                    min_lever_arm: section.min_lever_arm,
                    prev_depth: None,
                })
            }
            _ => None,
        };
        let agent: Option<Box<dyn HandAgent>> = match &scene.agent {
            None => None,
            Some(AgentSection::Scripted {
                subject,
                gesture,
                stop,
            }) => {
                let Some(w) = &wall else {
                    unreachable!("validate() requires a [virtual_wall] with a scripted hand")
                };
                let hand = ScriptedHand::new(
                    *subject, *gesture, *stop, &w.wall, &incision0, length, scene.dt, scene.seed,
                )
                .map_err(|e| SceneError::Invalid {
                    path: scene_path.to_owned(),
                    field: e.field().to_string(),
                    value: e.value_text(),
                    requirement: e.requirement(),
                })?;
                Some(Box::new(hand))
            }
            Some(AgentSection::Replay {
                file,
                stiffness,
                damping,
            }) => {
                let path = scene_path
                    .parent()
                    .unwrap_or_else(|| Path::new("."))
                    .join(file);
                let imp = Impedance {
                    stiffness: *stiffness,
                    damping: *damping,
                };
                Some(Box::new(ReplayHand::from_csv(&path, Some(imp))?))
            }
            Some(AgentSection::Live {
                address,
                stiffness,
                damping,
                stale_after,
                wait_first,
            }) => {
                let live_err = |message: String| WorldError::Live {
                    scene: scene_path.to_owned(),
                    address: address.clone(),
                    message,
                };
                let addr = address
                    .parse()
                    .map_err(|e: std::net::AddrParseError| live_err(e.to_string()))?;
                let hand = LiveHand::bind(
                    addr,
                    Impedance {
                        stiffness: *stiffness,
                        damping: *damping,
                    },
                    std::time::Duration::from_secs_f64(*stale_after),
                    std::time::Duration::from_secs_f64(*wait_first),
                )
                .map_err(|e| live_err(e.to_string()))?;
                Some(Box::new(hand))
            }
        };
        let truth = Truth {
            wrist_world: wrist0,
            dir_world: dir0,
            tip_world: wrist0 + dir0.into_inner() * length,
            incision_world: incision0,
        };
        Ok(Self {
            body_wall,
            incision: scene.incision.motion.clone(),
            target: scene.controller.target.clone(),
            wall,
            agent,
            truth,
            last_haptic_force: Vector3::zeros(),
            sensors: JointSensors {
                encoder_resolution: s.encoder_resolution_deg.to_radians(),
                encoder_noise_std: s.encoder_noise_std_deg.to_radians(),
                wrist_noise_std: s.wrist_noise_std_deg.to_radians(),
                wrist_quantization: s.wrist_quantization_deg.to_radians(),
                dropout_probability: s.dropout_probability,
            },
            bank,
            rng: ChaCha8Rng::seed_from_u64(scene.seed),
            dt: scene.dt,
            substeps: scene.physics_substeps,
            kp: scene.controller.stiffness,
            kd: scene.controller.damping,
            gravity_compensation: scene.controller.gravity_compensation,
            gravity_world,
            torque_limits,
            step: 0,
            q_true: q0.clone(),
            // Before the first sample the controller sees the start pose.
            q_meas: q0.clone(),
            gravity_tau: vec![0.0; n],
            fk: FkScratch::default(),
            wrist_meas_prev: None,
            wrist_vel_filtered: Vector3::zeros(),
            last_force: Vector3::zeros(),
            last_deflection: 0.0,
            arm,
            physics,
        })
    }

    /// The estimators in the loop.
    pub fn estimators(&self) -> &EstimatorBank {
        &self.bank
    }

    /// The arm (kinematics and roles).
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// World poses of the trocar joint's frames (on the incision and on the shaft) as the
    /// physics engine holds them after the last step's re-anchoring.
    pub fn trocar_frames_world(&self) -> Option<(Isometry3<f64>, Isometry3<f64>)> {
        self.physics.trocar_frames_world()
    }

    /// World poses of every link of the chain (`arm().chain.links` order) at the true
    /// configuration, into `out`.
    pub fn link_poses_world(&mut self, out: &mut Vec<Isometry3<f64>>) {
        self.physics.read_joint_positions(&mut self.q_true);
        self.arm.chain.poses(
            &self.arm.world_from_root,
            &self.q_true,
            out,
            &mut self.fk.frames,
        );
    }

    /// The control period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The body-wall state of the true instrument at time `t`.
    fn shaft_state(&mut self, t: f64) -> ShaftState {
        self.physics.read_joint_positions(&mut self.q_true);
        let (wrist, dir) = self.arm.wrist_and_direction(&self.q_true, &mut self.fk);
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

    /// Mechanical energy: kinetic + gravitational + stored in the body wall, J.
    pub fn energy(&mut self) -> f64 {
        let t = self.step as f64 * self.dt;
        let s = self.shaft_state(t);
        self.physics.kinetic_energy()
            + self.physics.potential_energy()
            + self.body_wall.stored_energy(&s)
    }

    /// One control period.
    pub fn step(&mut self) -> StepReport {
        let t0 = self.step as f64 * self.dt;
        let t1 = (self.step + 1) as f64 * self.dt;
        let last = self.arm.chain.links.len() - 1;

        // 2. The hand, on what it perceives of the state at t0.
        let hand = match self.agent.as_mut() {
            Some(agent) => {
                let (v, _) = self.physics.link_velocity_at(last, &self.truth.wrist_world);
                let action: HandAction = agent.act(&Perception {
                    t: t0,
                    handle_world: self.truth.wrist_world,
                    handle_velocity_world: v,
                    incision_world: self.incision.position_world(t0),
                    haptic_force_world: self.last_haptic_force,
                    tip_world: self.truth.tip_world,
                });
                Some(HandReport {
                    force_world: action.force_world,
                    phase: action.phase,
                    stop: action.stop,
                    target_world: agent.target_world(),
                })
            }
            None => None,
        };

        // 3. Controller on the measured wrist: impedance towards the target (or damping alone
        // when a hand moves the robot), the virtual wall at the selected tip estimate, gravity.
        let (wrist_meas, _) = self.arm.wrist_and_direction(&self.q_meas, &mut self.fk);
        if let Some(prev) = self.wrist_meas_prev {
            // Velocity from encoder differences, low-passed at ≈ 80 Hz (α = 0.4 at 1 kHz).
            let raw = (wrist_meas - prev) / self.dt;
            self.wrist_vel_filtered += (raw - self.wrist_vel_filtered) * 0.4;
        }
        self.wrist_meas_prev = Some(wrist_meas);
        let (mut force, target) = match &self.target {
            Some(circle) => {
                let target = circle.position_world(t0);
                let target_vel = (circle.position_world(t0 + 0.5 * self.dt)
                    - circle.position_world(t0 - 0.5 * self.dt))
                    / self.dt;
                (
                    (target - wrist_meas) * self.kp
                        + (target_vel - self.wrist_vel_filtered) * self.kd,
                    Some(target),
                )
            }
            None => (-self.wrist_vel_filtered * self.kd, None),
        };
        let mut wall = None;
        if let Some(wc) = self.wall.as_mut() {
            let depth = self.bank.tip(wc.tip).map(|t| wc.wall.penetration(&t));
            let rate = match (depth, wc.prev_depth) {
                (Some(d), Some(p)) => (d - p) / self.dt,
                _ => 0.0,
            };
            wc.prev_depth = depth;
            let tip_force = depth.map_or_else(Vector3::zeros, |d| wc.wall.tip_force(d, rate));
            let haptic = self.bank.outputs()[wc.lever]
                .fulcrum_world
                .and_then(|f| {
                    wrist_force_through_lever(
                        &tip_force,
                        &wrist_meas,
                        &f,
                        self.arm.instrument_length,
                        wc.min_lever_arm,
                    )
                })
                .unwrap_or_else(Vector3::zeros);
            force += haptic;
            self.last_haptic_force = haptic;
            wall = Some(WallReport {
                true_penetration: f64::NAN, // after the step, below
                estimated_penetration: depth,
                tip_force_world: tip_force,
                haptic_force_world: haptic,
            });
        }
        let jac = self.arm.actuated_jacobian(&self.fk);
        if self.gravity_compensation {
            self.arm.chain.gravity_torques(
                &self.arm.world_from_root,
                &self.q_meas,
                &self.gravity_world,
                &mut self.fk.links,
                &mut self.fk.frames,
                &mut self.gravity_tau,
            );
        } else {
            self.gravity_tau.fill(0.0);
        }
        let bias: [f64; 3] = std::array::from_fn(|c| -self.gravity_tau[self.arm.actuated[c]]);
        let (torques, torque_limited) = joint_torques(&jac, &force, &bias, &self.torque_limits);
        // Joint axes for the torques, at the true configuration (the motors act on the real joints).
        self.physics.read_joint_positions(&mut self.q_true);
        self.arm.wrist_and_direction(&self.q_true, &mut self.fk);
        let axes: [Vector3<f64>; 3] =
            std::array::from_fn(|c| self.arm.joint_axis_world(self.arm.actuated[c], &self.fk));
        let hand_force = hand.map_or_else(Vector3::zeros, |h| h.force_world);

        // 4–5. Physics substeps, the body wall recomputed on each.
        let sub_dt = self.dt / self.substeps as f64;
        for s in 0..self.substeps {
            let t = t0 + s as f64 * sub_dt;
            let shaft = self.shaft_state(t);
            let wrench = self.body_wall.wrench(&shaft, sub_dt);
            // The linear lateral part is integrated implicitly by the trocar joint; only the
            // rest of the model's force is applied explicitly.
            let explicit =
                wrench.force_world - self.body_wall.implicit_lateral(sub_dt).force(&shaft);
            self.physics.update_trocar(
                &shaft.incision_world,
                &self.incision.position_world(t + sub_dt),
                &shaft.crossing_world(),
                &shaft.dir_world,
            );
            self.physics.clear_forces();
            for (c, axis) in axes.iter().enumerate() {
                self.physics
                    .apply_joint_torque(self.arm.actuated[c], axis, torques[c]);
            }
            self.physics
                .apply_force_at_point(last, &explicit, &shaft.crossing_world());
            self.physics.apply_torque(last, &wrench.torque_world);
            // The hand holds the handle at the wrist point: no torque on the passive wrist.
            self.physics
                .apply_force_at_point(last, &hand_force, &shaft.wrist_world);
            self.last_force = wrench.force_world;
            self.last_deflection = shaft.lateral_offset().norm();
            self.physics.step();
            let after = self.shaft_state(t + sub_dt);
            self.body_wall.advance(&after, sub_dt);
        }
        self.step += 1;

        // 6. Sensors.
        self.physics.read_joint_positions(&mut self.q_true);
        let ok = self.sensors.read(
            &self.q_true,
            &self.arm.actuated,
            &self.arm.wrist,
            &mut self.rng,
            &mut self.q_meas,
        );
        let (p_meas, i_meas) = self.arm.wrist_and_direction(&self.q_meas, &mut self.fk);
        let sample = if ok {
            Sample {
                t: t1,
                p_world: p_meas.coords,
                dir_world: i_meas.into_inner(),
            }
        } else {
            Sample::missing(t1)
        };
        // 7. Estimators.
        let _ = self.bank.update(&sample);
        // 8. Report.
        let (wrist, dir) = self.arm.wrist_and_direction(&self.q_true, &mut self.fk);
        self.truth = Truth {
            wrist_world: wrist,
            dir_world: dir,
            tip_world: wrist + dir.into_inner() * self.arm.instrument_length,
            incision_world: self.incision.position_world(t1),
        };
        if let (Some(w), Some(wc)) = (wall.as_mut(), self.wall.as_ref()) {
            w.true_penetration = wc.wall.penetration(&self.truth.tip_world);
        }
        StepReport {
            step: self.step,
            t: t1,
            truth: self.truth,
            sample,
            body_wall_force_world: self.last_force,
            body_wall_deflection: self.last_deflection,
            torques,
            torque_limited,
            target_world: target,
            hand,
            wall,
        }
    }

    /// The virtual wall, if the scene has one.
    pub fn virtual_wall(&self) -> Option<&VirtualWall> {
        self.wall.as_ref().map(|w| &w.wall)
    }

    /// What the live hand's stream delivered, for scenes with a live hand.
    pub fn live_stats(&self) -> Option<LiveStats> {
        self.agent.as_ref().and_then(|a| a.live_stats())
    }

    /// The joint positions the controller last measured (`q` order), rad.
    pub fn measured_joint_positions(&self) -> &[f64] {
        &self.q_meas
    }

    /// Whether a hand drives the scene.
    pub fn has_hand(&self) -> bool {
        self.agent.is_some()
    }
}
