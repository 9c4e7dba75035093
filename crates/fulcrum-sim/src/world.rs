//! The one loop (DESIGN.md): incision, controller, body wall, physics, sensors, estimators.

use crate::arm::{Arm, FkScratch};
use crate::body_wall::{BodyWall, ShaftState};
use crate::motion::{IncisionMotion, WristCircle};
use crate::physics::{LoadOptions, PhysicsRobot};
use crate::robot::{KinematicChain, RobotError, read_urdf};
use crate::scene::{Scene, SceneError};
use crate::sensors::JointSensors;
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
    /// The wrist target, m.
    pub target_world: Point3<f64>,
}

/// The simulated world of a scene.
pub struct World {
    arm: Arm,
    physics: PhysicsRobot,
    body_wall: Box<dyn BodyWall>,
    incision: IncisionMotion,
    target: WristCircle,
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
        // Start: the wrist on the target at t = 0, the instrument through the incision.
        let wrist0 = scene.controller.target.position_world(0.0);
        let incision0 = scene.incision.motion.position_world(0.0);
        let dir0 = Unit::try_new(incision0 - wrist0, 1e-6).ok_or_else(|| SceneError::Invalid {
            path: scene_path.to_owned(),
            field: "controller.target".into(),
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
        Ok(Self {
            body_wall,
            incision: scene.incision.motion.clone(),
            target: scene.controller.target.clone(),
            sensors: JointSensors {
                encoder_resolution: s.encoder_resolution_deg.to_radians(),
                encoder_noise_std: s.encoder_noise_std_deg.to_radians(),
                wrist_noise_std: s.wrist_noise_std_deg.to_radians(),
                wrist_quantization: s.wrist_quantization_deg.to_radians(),
                dropout_probability: s.dropout_probability,
            },
            bank: scene.estimators.build().map_err(|e| SceneError::Invalid {
                path: scene_path.to_owned(),
                field: format!("estimators.{}", e.section),
                value: e.source.to_string(),
                requirement: "valid estimator parameters",
            })?,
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

        // 2–3. Controller on the measured wrist: impedance towards the target + gravity.
        let target = self.target.position_world(t0);
        let target_vel = (self.target.position_world(t0 + 0.5 * self.dt)
            - self.target.position_world(t0 - 0.5 * self.dt))
            / self.dt;
        let (wrist_meas, _) = self.arm.wrist_and_direction(&self.q_meas, &mut self.fk);
        if let Some(prev) = self.wrist_meas_prev {
            // Velocity from encoder differences, low-passed at ≈ 80 Hz (α = 0.4 at 1 kHz).
            let raw = (wrist_meas - prev) / self.dt;
            self.wrist_vel_filtered += (raw - self.wrist_vel_filtered) * 0.4;
        }
        self.wrist_meas_prev = Some(wrist_meas);
        let force =
            (target - wrist_meas) * self.kp + (target_vel - self.wrist_vel_filtered) * self.kd;
        let jac = self.arm.actuated_jacobian(&self.fk);
        let tau_task = jac.transpose() * force;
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
        let mut torques = [0.0; 3];
        for (c, &d) in self.arm.actuated.iter().enumerate() {
            let lim = self.torque_limits[c];
            torques[c] = (tau_task[c] - self.gravity_tau[d]).clamp(-lim, lim);
        }
        // Joint axes for the torques, at the true configuration (the motors act on the real joints).
        self.physics.read_joint_positions(&mut self.q_true);
        self.arm.wrist_and_direction(&self.q_true, &mut self.fk);
        let axes: [Vector3<f64>; 3] =
            std::array::from_fn(|c| self.arm.joint_axis_world(self.arm.actuated[c], &self.fk));

        // 4–5. Physics substeps, the body wall recomputed on each.
        let sub_dt = self.dt / self.substeps as f64;
        let last = self.arm.chain.links.len() - 1;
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
        StepReport {
            step: self.step,
            t: t1,
            truth: Truth {
                wrist_world: wrist,
                dir_world: dir,
                tip_world: wrist + dir.into_inner() * self.arm.instrument_length,
                incision_world: self.incision.position_world(t1),
            },
            sample,
            body_wall_force_world: self.last_force,
            body_wall_deflection: self.last_deflection,
            torques,
            target_world: target,
        }
    }
}
