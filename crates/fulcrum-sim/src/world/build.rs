//! Building a world from its scene: the arm from the URDF, the start pose and its checks, the
//! physics, the fixtures, the hand and the estimators.

use super::*;

/// Builds a [`World`] from a scene, optionally with parts the scene schema does not describe.
pub struct WorldBuilder<'a> {
    scene: &'a CompiledScene,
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
        World::build(self.scene, self.body_wall, self.hand)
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
    /// Builds the world of the scene file at `scene_path`.
    pub fn from_file(scene_path: &Path) -> Result<Self, WorldError> {
        Self::new(&Scene::load(scene_path)?)
    }

    /// Builds the world of a compiled scene (checked once, when it was compiled: nothing is
    /// checked again here but what needs the URDF).
    pub fn new(scene: &CompiledScene) -> Result<Self, WorldError> {
        Self::build(scene, None, None)
    }

    /// Compiles `scene` (a scene changed in code; its paths resolved against `scene_path`'s
    /// folder) and builds its world: one check, as [`World::new`] of its compiled form.
    pub fn from_scene(scene: &Scene, scene_path: &Path) -> Result<Self, WorldError> {
        Self::new(&scene.clone().compile(scene_path)?)
    }

    /// A builder for the world of `scene`, to replace parts of it (e.g. the body wall).
    pub fn builder(scene: &CompiledScene) -> WorldBuilder<'_> {
        WorldBuilder {
            scene,
            body_wall: None,
            hand: None,
        }
    }

    fn build(
        compiled: &CompiledScene,
        body_wall: Option<Box<dyn BodyWall>>,
        hand: Option<Box<dyn HandAgent>>,
    ) -> Result<Self, WorldError> {
        let (scene, scene_path): (&Scene, &Path) = (compiled, compiled.path());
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
                live_address: compiled.live_address(),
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
}
