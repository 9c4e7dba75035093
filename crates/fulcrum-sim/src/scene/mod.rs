//! Scene files (`scenes/*.toml`): the robot and the roles of its joints, the start pose, the
//! incision and how it moves, the body wall, the sensors, the controller and its scripted wrist
//! target, the haptic virtual wall and fixtures, the comanipulating hand, the estimators, duration and seed. Unknown keys are rejected; every value is checked
//! before anything runs, and an error names the file, the field and the value.

pub use crate::agent::{AgentSection, LiveSection, ReplaySection, ScriptedSection};
pub use crate::body_wall::{BodyWallSection, InclinationSection, LateralModel};
pub use crate::controller::ControllerSection;
pub use crate::error::{Fields, SceneError, number_text};
use crate::estimators::EstimatorsConfig;
pub use crate::expect::Expectation;
pub use crate::fixtures::{ColliderSection, FixtureSection, FixtureShape, Guards, Origin, Role};
pub use crate::haptics::VirtualWallSection;
use crate::motion::IncisionMotion;
use crate::range::{FieldError, OutOfRange, TomlError, located};
pub use crate::range::{
    MAX_DURATION, MAX_MAGNITUDE, NonNegative, Positive, SimDuration, Substeps, TimeStep,
};
pub use crate::sensors::SensorsSection;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod compiled;
mod validate;
pub use compiled::{CompiledScene, validations_on_this_thread};

/// A scene, as written in TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name used for output files (default: the file's stem).
    #[serde(default)]
    pub name: Option<String>,
    /// Simulated time, s.
    pub duration: SimDuration,
    /// Control, sensor and estimator period, s (default: 0.001).
    #[serde(default = "default_dt")]
    pub dt: TimeStep,
    /// Physics substeps per control step: the body wall is recomputed on each
    /// (default: 1; the wall's stiff linear part is implicit, so one is stable; 4 make the energy
    /// of a passive system strictly monotone step to step, at about 4× the cost).
    #[serde(default = "default_substeps")]
    pub physics_substeps: Substeps,
    /// Seed of every noise source (default: 0).
    #[serde(default)]
    pub seed: u64,
    /// Gravity, world frame, m/s² (default: [0, 0, −9.81]).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// The robot.
    pub robot: RobotSection,
    /// Where the robot starts.
    #[serde(default)]
    pub start: StartSection,
    /// The incision.
    pub incision: IncisionSection,
    /// The body wall.
    pub body_wall: BodyWallSection,
    /// What the robot measures.
    #[serde(default)]
    pub sensors: SensorsSection,
    /// The wrist controller and its scripted target.
    #[serde(default)]
    pub controller: ControllerSection,
    /// The haptic virtual wall the robot renders at an estimated tip (default: none).
    #[serde(default)]
    pub virtual_wall: Option<VirtualWallSection>,
    /// Virtual fixtures of any shape, rendered like the wall (`[[fixtures]]`; default: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fixtures: Vec<FixtureSection>,
    /// The hand comanipulating the instrument (default: none; the robot follows
    /// `controller.target` alone).
    #[serde(default)]
    pub agent: Option<AgentSection>,
    /// The estimators in the loop.
    #[serde(default)]
    pub estimators: EstimatorsConfig,
    /// What the run must show (`[[expect]]`, checked by `fulcrum run` and `fulcrum test`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub expect: Vec<Expectation>,
}

fn default_dt() -> TimeStep {
    TimeStep::of(1e-3)
}
fn default_substeps() -> Substeps {
    Substeps::of(1)
}
fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// `[robot]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// URDF file, relative to the scene file.
    pub urdf: PathBuf,
    /// Position of the URDF root in the world, m.
    #[serde(default)]
    pub base_position: [f64; 3],
    /// Orientation of the URDF root (roll, pitch, yaw about fixed x, y, z), degrees.
    #[serde(default)]
    pub base_rpy_deg: [f64; 3],
    /// Joints the controller drives (three, placing the wrist).
    pub actuated: Vec<String>,
    /// Passive wrist joints (their axes must meet at the wrist point).
    pub wrist: Vec<String>,
    /// The instrument's link.
    pub instrument_link: String,
    /// Instrument axis in the instrument link's frame, wrist towards tip (default: [0, 0, −1]).
    #[serde(default = "default_axis")]
    pub instrument_axis: [f64; 3],
    /// Wrist point to tip, m (default: 0.4).
    #[serde(default = "default_length")]
    pub instrument_length: Positive,
    /// The shaft's radius, m: what a fixture guarding the shaft keeps out, and the capsule that
    /// touches a fixture's collider (default: 0.0025, a 5 mm instrument; at most 0.05).
    #[serde(default = "default_instrument_radius")]
    pub instrument_radius: Positive,
    /// Torque limit of each actuated joint, N·m (default: the URDF's effort limits).
    #[serde(default)]
    pub torque_limits: Option<Vec<Positive>>,
    /// Viscous damping of each wrist joint, N·m·s/rad (default: the URDF's `<dynamics>`).
    #[serde(default)]
    pub wrist_damping: Option<Vec<NonNegative>>,
    /// Dry friction of each wrist joint, N·m (default: the URDF's `<dynamics>`).
    #[serde(default)]
    pub wrist_friction: Option<Vec<NonNegative>>,
}

fn default_axis() -> [f64; 3] {
    [0.0, 0.0, -1.0]
}
fn default_length() -> Positive {
    Positive::of(0.4)
}
/// The default `robot.instrument_radius`, m.
pub const DEFAULT_INSTRUMENT_RADIUS: f64 = 0.0025;
fn default_instrument_radius() -> Positive {
    Positive::of(DEFAULT_INSTRUMENT_RADIUS)
}

/// `[start]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct StartSection {
    /// Wrist point at t = 0, world frame, m (default: the controller's target at t = 0; with
    /// a hand and no target, above the incision along the wall normal with the tip the
    /// gesture's warm-up clearance above the wall).
    #[serde(default)]
    pub wrist_world: Option<[f64; 3]>,
    /// Initial guess for the inverse kinematics, degrees, by joint name (default: the elbow-up
    /// guess `j_shoulder = −35`, `j_elbow = 70` when those joints exist, 0 otherwise).
    #[serde(default)]
    pub guess_deg: BTreeMap<String, f64>,
}

/// `[incision]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IncisionSection {
    /// How the incision moves.
    pub motion: IncisionMotion,
    /// Re-insertion: once the instrument has left the body (the shaft no longer crosses the
    /// incision: the tip above it, or the wrist below it), the trocar takes the shaft again when
    /// it crosses the incision within this distance of it, m. Absent: leaving the body ends the
    /// run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reinsertion_radius: Option<Positive>,
    /// The patient's skin at the incision: its outward normal, world frame (normalised on use;
    /// default `[0, 0, 1]`, up). The body is the half-space on the other side of the plane
    /// through the incision (moving with it): the wrist point, where the arm holds the
    /// instrument, may not enter it. Tilted 90° or more about the incision, the instrument has
    /// turned over through it and the run stops (`StopCause::InsideBody`).
    #[serde(default = "default_skin_normal")]
    pub skin_normal: [f64; 3],
}

fn default_skin_normal() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl Scene {
    /// Reads and compiles a scene file ([`CompiledScene::read`] also gives its text).
    pub fn load(path: &Path) -> Result<CompiledScene, SceneError> {
        CompiledScene::read(path).map(|(scene, _)| scene)
    }

    /// A scene from its TOML text, not yet validated as a whole (`path` is the file, for
    /// messages). A value out of its field's range is a [`SceneError::Invalid`] naming the dotted
    /// field, as [`Scene::compile`]'s are.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SceneError> {
        crate::range::parse_toml(text).map_err(|e| match e {
            TomlError::Syntax(message) => SceneError::Parse {
                path: path.to_owned(),
                message,
            },
            TomlError::Field { error, line } => field_error(path, error, line),
        })
    }

    /// A scene from a TOML tree (a scene with values set by path), not yet validated as a whole.
    pub fn from_value(tree: toml::Value, path: &Path) -> Result<Self, SceneError> {
        located(tree).map_err(|e| field_error(path, e, None))
    }

    /// Reads the files the scene refers to besides its URDF (a table wall's curve, the fixtures'
    /// meshes), relative to
    /// the scene file at `path`; [`Scene::load`] does it, a scene built from text must too.
    pub fn resolve_files(&mut self, path: &Path) -> Result<(), SceneError> {
        let dir = path.parent().unwrap_or_else(|| Path::new("."));
        self.body_wall.resolve(dir).map_err(|e| SceneError::Table {
            path: path.to_owned(),
            at: e.at,
            message: e.message,
        })?;
        for (k, f) in self.fixtures.iter_mut().enumerate() {
            f.resolve(dir, path, k)?;
        }
        Ok(())
    }

    /// The name of the scene: `name`, or the file stem.
    pub fn name_or(&self, path: &Path) -> String {
        self.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy().into_owned())
        })
    }

    /// The URDF path, resolved against the scene file's folder.
    pub fn urdf_path(&self, scene_path: &Path) -> PathBuf {
        scene_path
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join(&self.robot.urdf)
    }

    /// The estimator bank of `[estimators]`, its tips at the robot's instrument length. An
    /// `estimators.instrument_length` that differs from `robot.instrument_length` is an error
    /// naming both (the tips would be computed for another instrument than the one simulated).
    pub fn build_estimators(
        &self,
        path: &Path,
    ) -> Result<fulcrum_estimation::EstimatorBank, SceneError> {
        let length = self.robot.instrument_length.get();
        if let Some(l) = self.estimators.instrument_length
            && l != length
        {
            return Err(SceneError::Invalid {
                path: path.to_owned(),
                field: "estimators.instrument_length".into(),
                value: format!("{l} (robot.instrument_length = {length})"),
                requirement: "left out in a scene, or equal to robot.instrument_length: the tips use the robot's instrument",
            });
        }
        let rate =
            self.estimators
                .rate_for_step(self.dt.get())
                .map_err(|(value, requirement)| SceneError::Invalid {
                    path: path.to_owned(),
                    field: "estimators.sample_rate_hz".into(),
                    value,
                    requirement,
                })?;
        self.estimators
            .build_for(length, rate)
            .map_err(|e| match &e.source {
                // A parameter out of range: named as a field of its table.
                fulcrum_estimation::BankError::Param(p) => SceneError::Invalid {
                    path: path.to_owned(),
                    field: if e.section.is_empty() || e.section == "estimators" {
                        format!("estimators.{}", p.field())
                    } else {
                        format!("estimators.{}.{}", e.section, p.field())
                    },
                    value: p.value_text(),
                    requirement: p.requirement(),
                },
                _ => SceneError::Invalid {
                    path: path.to_owned(),
                    field: format!("estimators.{}", e.section),
                    value: e.source.to_string(),
                    requirement: "valid estimator parameters",
                },
            })
    }
}

/// A field that could not be read: out of its range ([`SceneError::Invalid`]), or of the wrong
/// type, unknown, missing ([`SceneError::Parse`], with the line when the parser knows it).
fn field_error(path: &Path, e: FieldError, line: Option<usize>) -> SceneError {
    match OutOfRange::decode(&e.message) {
        Some(r) => SceneError::Invalid {
            path: path.to_owned(),
            field: e.field,
            value: r.value,
            requirement: r.requirement,
        },
        None => SceneError::Parse {
            path: path.to_owned(),
            message: e.text(line),
        },
    }
}

/// The most steps a scene may ask for.
pub const MAX_STEPS: f64 = 1e10;
/// The most physics substeps per control step.
pub const MAX_SUBSTEPS: usize = Substeps::MAX;
