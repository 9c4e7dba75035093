//! What a task is asked to be: its kind, its action, its settings ([`TaskConfig`]), and the
//! errors of a task ([`TaskError`]).

use super::{CircleRewards, HapticRewards, ObservationUnits, Ranges};
use fulcrum_record::RecordError;
use fulcrum_sim::world::WorldError;
use std::path::PathBuf;

/// Which task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// `fulcrum/HapticWall-v1`.
    HapticWall,
    /// `fulcrum/FulcrumCircle-v1`.
    Circle,
}

/// What a HapticWall action commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// The velocity of the tip the hand aims at, `max_speed` per unit of action: the hand holds
    /// the handle where the instrument, through the incision the person sees, puts its tip
    /// there (as the scripted subject aims), an impedance pulling the handle towards it.
    Tip,
    /// The velocity of the hand's set point (the handle), `max_speed` per unit of action; the
    /// hand is an impedance pulling the handle towards it (the fulcrum's inversion and scaling
    /// are the agent's to learn).
    Hand,
    /// The force on the handle, `max_force` per unit of action.
    Force,
}

/// A task's settings (the Python environments' keyword arguments).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskConfig {
    /// The task.
    pub kind: TaskKind,
    /// Env steps per second (default: 50); must divide the scene's physics rate.
    pub control_hz: f64,
    /// Env steps of an episode before truncation (default: HapticWall 1000, FulcrumCircle
    /// 500, randomized 150: 20 s, 10 s and 3 s at 50 Hz).
    pub max_episode_steps: Option<u64>,
    /// HapticWall: what the action commands (default: [`ActionMode::Tip`]).
    pub action: ActionMode,
    /// HapticWall, hand: the set point's speed at an action of 1, m/s (default: 0.1).
    pub max_speed: f64,
    /// HapticWall: the force at an action of 1 (force mode), and the most the hand ever
    /// pushes, N (default: 20).
    pub max_force: f64,
    /// FulcrumCircle: the wrist target's offset at an action of 1, m (default: 0.1).
    pub max_offset: f64,
    /// FulcrumCircle: the estimate whose error is scored (default: the first).
    pub estimator: Option<String>,
    /// HapticWall: start at the scripted subject's slide (default: true, when the scene has a
    /// scripted hand).
    pub warm_start: bool,
    /// HapticWall: the scene's scripted subject acts and the action is ignored (the baseline
    /// the tasks' scores are compared with).
    pub scripted: bool,
    /// HapticWall's weights.
    pub haptic: HapticRewards,
    /// FulcrumCircle's weights.
    pub circle: CircleRewards,
    /// Record every episode as `<folder>/<scene>-episode-<k>.rrd`.
    pub record: Option<PathBuf>,
    /// Draw each episode's setting from these ranges ([`super::randomize`]; default: none, the
    /// scene as written).
    pub randomize: Option<Ranges>,
    /// The observation's units (default: SI).
    pub observation: ObservationUnits,
    /// The response time of the hand (HapticWall) or of the wrist target (FulcrumCircle) to
    /// the action: a first-order lag of this time constant, s (default: 0, none; the `-v2`
    /// tasks 0.2 s, a hand's bandwidth of ~1 Hz).
    pub response_time: f64,
}

impl TaskConfig {
    /// The defaults of `kind`.
    pub fn new(kind: TaskKind) -> Self {
        Self {
            kind,
            control_hz: 50.0,
            max_episode_steps: None,
            action: ActionMode::Tip,
            max_speed: 0.1,
            max_force: 20.0,
            max_offset: 0.1,
            estimator: None,
            warm_start: true,
            scripted: false,
            haptic: HapticRewards::default(),
            circle: CircleRewards::default(),
            record: None,
            randomize: None,
            observation: ObservationUnits::Si,
            response_time: 0.0,
        }
    }
}

/// What a task could not do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// A task argument out of its range.
    #[error("{field} = {value} is invalid: it must be {requirement}")]
    Argument {
        /// The argument, as the Python environments name it.
        field: &'static str,
        /// Its value, as text.
        value: String,
        /// What it must be.
        requirement: String,
    },
    /// The randomized task's ranges (`randomize`), the message naming the ranges and values.
    #[error("{0}")]
    Ranges(String),
    /// The scene or its world.
    #[error(transparent)]
    World(#[from] WorldError),
    /// The episode's recording.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The recordings' folder.
    #[error("record = {folder}: cannot create the folder: {message}")]
    Folder {
        /// The folder.
        folder: PathBuf,
        /// What the file system said.
        message: String,
    },
    /// The warm start did not reach the scripted subject's slide.
    #[error("{scene}: the warm start ended before the scripted subject's slide: {reason}")]
    WarmStart {
        /// The scene file.
        scene: PathBuf,
        /// Why.
        reason: String,
    },
}

pub(super) fn argument(field: &'static str, value: f64, requirement: &str) -> TaskError {
    TaskError::Argument {
        field,
        value: fulcrum_sim::scene::number_text(value),
        requirement: requirement.to_owned(),
    }
}
