//! The learning tasks: a world of a scene driven at a control rate by an agent's normalised
//! actions, with the task's observation, reward terms and endings ([`score`]). The Gymnasium
//! environments of the Python package (`fulcrum.envs`) are thin wrappers of [`TaskEnv`]; the
//! physics, the haptic loop and the estimators run at the scene's rate (1 kHz) inside.
//!
//! - **HapticWall** (Sec. V-D): slide the true tip over the virtual wall in soft contact,
//!   inserting deeper through the fulcrum, until full insertion. The episode starts where the
//!   scene's scripted subject starts its slide (its warm-up and approach are run first), and the
//!   agent's hand takes over: an impedance (the subject's stiffness and damping) whose set
//!   point moves at the commanded velocity (`action = hand`), or a force on the handle
//!   (`action = force`).
//! - **FulcrumCircle**: move the wrist (a target offset from its start, held by the robot's
//!   impedance controller) so that the chosen fulcrum estimate converges; the reward is the
//!   error it loses.

mod observation;
pub mod randomize;
pub mod score;

pub use observation::ObservationUnits;
pub use randomize::{Ranges, Setting};

pub use score::{
    CircleRewards, CircleScore, Ending, HapticRewards, HapticScore, Terms, Tissue, TrueStep,
    withdrawn,
};

use fulcrum_record::{RecordError, RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::agent::{HandPhase, Impedance, StopCriterion, StopReason, Subject};
use fulcrum_sim::scene::{AgentSection, CompiledScene, Scene};
use fulcrum_sim::world::{StepInput, StepReport, World, WorldError};
use nalgebra::{Point3, Vector3};
use std::path::{Path, PathBuf};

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
    /// Draw each episode's setting from these ranges ([`randomize`]; default: none, the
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

fn argument(field: &'static str, value: f64, requirement: &str) -> TaskError {
    TaskError::Argument {
        field,
        value: fulcrum_sim::scene::number_text(value),
        requirement: requirement.to_owned(),
    }
}

/// What one env step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The reward, by term (over the step's physics steps).
    pub terms: Terms,
    /// The episode ended on this step ([`StepOutcome::ending`] says how).
    pub terminated: bool,
    /// The episode reached its length.
    pub truncated: bool,
    /// How it ended.
    pub ending: Option<Ending>,
}

enum Score {
    Haptic(Box<HapticScore>),
    Circle(CircleScore),
}

/// The state of one episode.
struct Episode {
    score: Score,
    env_steps: u64,
    start_wrist: Point3<f64>,
    /// The hand's set point (HapticWall, hand and tip modes): the handle's target.
    set_point: Point3<f64>,
    /// The tip the hand aims at (tip mode).
    tip_aim: Point3<f64>,
    /// The action held over the current env step, scaled (N, m/s or m).
    command: Vector3<f64>,
    /// What the hand (or the wrist target) does this physics step: the command after the
    /// response time's first-order lag (the command itself without one).
    response: Vector3<f64>,
    hand_force: Vector3<f64>,
    last: Option<StepReport>,
    terms: Terms,
    ending: Option<Ending>,
    recorder: Option<RrdRecorder>,
}

/// The most physics steps one env step may take (Gymnasium's frame skip): with a 1 kHz scene,
/// a control rate of at least 1 Hz. One `step()` stays a bounded piece of work whatever
/// `control_hz` asks.
pub const MAX_PHYSICS_STEPS_PER_ACTION: u64 = 1000;

/// The most draws of a randomized HapticWall's start (see [`TaskEnv::reset`]).
pub const MAX_REDRAWS: u32 = 8;

/// One task environment: a world, its episode and the task's settings.
pub struct TaskEnv {
    scene: CompiledScene,
    /// The scene as written, each episode's drawn from it (randomized tasks).
    base: Option<Scene>,
    setting: Option<Setting>,
    scales: Vec<f64>,
    path: PathBuf,
    cfg: TaskConfig,
    world: World,
    episode: Episode,
    per_action: u64,
    max_steps: u64,
    estimator: usize,
    labels: Vec<String>,
    hand: Impedance,
    criterion: StopCriterion,
    bounds: Vec<f32>,
    episodes: u64,
}

impl TaskEnv {
    /// The task on `scene`, its first episode with `seed`.
    pub fn new(scene: &CompiledScene, cfg: TaskConfig, seed: u64) -> Result<Self, TaskError> {
        let mut cfg = cfg;
        if let Some(r) = cfg.randomize.as_mut() {
            r.check().map_err(|message| TaskError::Argument {
                field: "randomize",
                value: message,
                requirement: "within the limits it names".into(),
            })?;
        }
        let base = cfg.randomize.map(|_| scene.scene().clone());
        let (scene, setting) = Self::episode_scene(scene, base.as_ref(), &cfg, seed)?;
        let path = scene.path().to_owned();
        let world = match &setting {
            Some(drawn) => World::new(&scene).map_err(|e| drawn_error(seed, drawn, &e))?,
            None => World::new(&scene)?,
        };
        let (per_action, max_steps) = Self::steps(&cfg, world.dt())?;
        let labels: Vec<String> = world
            .estimators()
            .fulcrum_labels()
            .map(String::from)
            .collect();
        let estimator = match &cfg.estimator {
            None => 0,
            Some(l) => labels
                .iter()
                .position(|w| w == l)
                .ok_or_else(|| TaskError::Argument {
                    field: "estimator",
                    value: format!("{l:?}"),
                    requirement: format!(
                        "one of the scene's fulcrum estimates: {}",
                        labels.join(", ")
                    ),
                })?,
        };
        if cfg.kind == TaskKind::HapticWall && world.virtual_wall().is_none() {
            return Err(TaskError::Argument {
                field: "scene",
                value: path.display().to_string(),
                requirement: "a scene with a [virtual_wall] for HapticWall".into(),
            });
        }
        if cfg.scripted && !matches!(scene.agent, Some(AgentSection::Scripted(_))) {
            return Err(TaskError::Argument {
                field: "scripted",
                value: "True".into(),
                requirement: "used with a scene whose [agent] is scripted".into(),
            });
        }
        let (subject, criterion) = match &scene.agent {
            Some(AgentSection::Scripted(s)) => (s.subject, s.stop),
            _ => (Subject::default(), StopCriterion::default()),
        };
        let hand = Impedance {
            stiffness: subject.stiffness,
            damping: subject.damping,
        };
        let f = labels.len();
        let t = world.estimators().tip_labels().count();
        let groups = observation::layout(cfg.kind, f, t, cfg.max_offset, cfg.observation);
        let each = |v: fn(&observation::Group) -> f64| -> Vec<f64> {
            groups
                .iter()
                .flat_map(|g| std::iter::repeat_n(v(g), g.len))
                .collect()
        };
        let scales = each(|g| g.scale);
        let bounds = each(|g| g.bound * g.scale)
            .into_iter()
            .map(|b| b as f32)
            .collect();
        if let Some(dir) = &cfg.record {
            std::fs::create_dir_all(dir).map_err(|e| TaskError::Folder {
                folder: dir.clone(),
                message: e.to_string(),
            })?;
        }
        let episode = Self::placeholder(&world, &cfg, criterion)?;
        let mut env = Self {
            scene,
            base,
            setting,
            scales,
            path,
            cfg,
            world,
            episode,
            per_action,
            max_steps,
            estimator,
            labels,
            hand,
            criterion,
            bounds,
            episodes: 0,
        };
        if env.base.is_some() {
            // (A randomized start may be drawn again: `begin` builds the world it keeps.)
            env.begin(seed, false)?;
        } else {
            env.start_episode(false)?;
        }
        Ok(env)
    }

    /// Physics steps per env step and env steps per episode, from the arguments (checked:
    /// `control_hz`, `max_episode_steps`, the scales and the response time).
    fn steps(cfg: &TaskConfig, dt: f64) -> Result<(u64, u64), TaskError> {
        // An env step costs `per_action` physics steps: bounded, so that no argument makes one
        // `step()` a day's work (1e-9 Hz was 1e12 physics steps).
        let slowest = 1.0 / (dt * MAX_PHYSICS_STEPS_PER_ACTION as f64);
        if !(cfg.control_hz >= slowest * (1.0 - 1e-9) && cfg.control_hz <= 1.0 / dt * (1.0 + 1e-9))
        {
            return Err(argument(
                "control_hz",
                cfg.control_hz,
                &format!(
                    "in [{}, {}] Hz (the scene's physics rate, and at most \
                     {MAX_PHYSICS_STEPS_PER_ACTION} physics steps per env step)",
                    fulcrum_sim::range::number_text(slowest),
                    fulcrum_sim::range::number_text(1.0 / dt)
                ),
            ));
        }
        let ratio = 1.0 / (dt * cfg.control_hz);
        let per_action = ratio.round();
        if (ratio - per_action).abs() > 1e-6 * ratio {
            return Err(argument(
                "control_hz",
                cfg.control_hz,
                &format!(
                    "a divisor of the scene's physics rate, {} Hz (a whole number of physics \
                     steps per env step)",
                    1.0 / dt
                ),
            ));
        }
        let per_action = per_action as u64;
        let max_steps = match cfg.max_episode_steps {
            Some(n) if (1..=100_000_000).contains(&n) => n,
            Some(n) => return Err(argument("max_episode_steps", n as f64, "in [1, 1e8]")),
            None => match cfg.kind {
                TaskKind::HapticWall => (20.0 * cfg.control_hz).round().max(1.0) as u64,
                // Randomized, a budget: the estimate must converge within 3 s.
                TaskKind::Circle if cfg.randomize.is_some() => {
                    (3.0 * cfg.control_hz).round().max(1.0) as u64
                }
                TaskKind::Circle => (10.0 * cfg.control_hz).round().max(1.0) as u64,
            },
        };
        for (field, v, hi) in [
            ("max_speed", cfg.max_speed, 10.0),
            ("max_force", cfg.max_force, 1000.0),
            ("max_offset", cfg.max_offset, 1.0),
        ] {
            if !(v > 0.0 && v <= hi) {
                return Err(argument(field, v, &format!("in (0, {hi}]")));
            }
        }
        if !(0.0..=10.0).contains(&cfg.response_time) {
            return Err(argument("response_time", cfg.response_time, "in [0, 10] s"));
        }
        Ok((per_action, max_steps))
    }

    fn placeholder(
        world: &World,
        cfg: &TaskConfig,
        criterion: StopCriterion,
    ) -> Result<Episode, TaskError> {
        let score = match cfg.kind {
            TaskKind::HapticWall => {
                let normal = world
                    .virtual_wall()
                    .map_or_else(Vector3::z_axis, |w| w.normal_world);
                Score::Haptic(Box::new(
                    HapticScore::new(cfg.haptic, criterion, normal, 1.0 / world.dt()).map_err(
                        |e| TaskError::Argument {
                            field: "agent.stop",
                            value: e.to_string(),
                            requirement: "a valid unsafe-vibration criterion".into(),
                        },
                    )?,
                ))
            }
            TaskKind::Circle => Score::Circle(CircleScore::new(cfg.circle, None)),
        };
        let wrist = world.truth().wrist_world;
        Ok(Episode {
            score,
            env_steps: 0,
            start_wrist: wrist,
            set_point: wrist,
            tip_aim: world.truth().tip_world,
            command: Vector3::zeros(),
            response: Vector3::zeros(),
            hand_force: Vector3::zeros(),
            last: None,
            terms: Terms::default(),
            ending: None,
            recorder: None,
        })
    }

    /// A new episode with `seed`: the world built again (the same seed, the same episode, bit
    /// for bit).
    pub fn reset(&mut self, seed: u64) -> Result<(), TaskError> {
        self.finish_recording()?;
        self.begin(seed, true)
    }

    /// Builds the episode of `seed` and starts it. A randomized HapticWall whose scripted
    /// warm start leaves the tip out of soft contact (about 5 % of the default ranges' draws:
    /// the approach along a wall tilted towards the robot's base stops short of the tilt) is
    /// drawn again from a seed derived from `seed` and the attempt, up to [`MAX_REDRAWS`]
    /// times: the episodes that start well are the ones their seed draws, and the others are
    /// the same for the same seed.
    fn begin(&mut self, seed: u64, record: bool) -> Result<(), TaskError> {
        let mut draw = seed;
        for attempt in 1..=MAX_REDRAWS {
            self.build(draw)?;
            if self.base.is_none() || self.cfg.kind != TaskKind::HapticWall {
                break;
            }
            self.start_episode(false)?;
            if attempt == MAX_REDRAWS || !self.starts_out_of_contact() {
                break;
            }
            draw = crate::stats::run_seed(seed, attempt as usize, 1);
        }
        if self.base.is_some() && self.cfg.kind == TaskKind::HapticWall {
            // The warm start ran; recorded, it runs again (the same steps) into the recording.
            if !(record && self.cfg.record.is_some()) {
                self.episodes += u64::from(record);
                return Ok(());
            }
            self.build(draw)?;
        }
        self.start_episode(record)
    }

    /// Builds the scene and the world of `seed` (randomized: its drawn setting).
    fn build(&mut self, seed: u64) -> Result<(), TaskError> {
        if self.base.is_some() {
            let (scene, setting) =
                Self::episode_scene(&self.scene, self.base.as_ref(), &self.cfg, seed)?;
            self.scene = scene;
            self.setting = setting;
            self.world = World::new(&self.scene).map_err(|e| match &self.setting {
                Some(drawn) => drawn_error(seed, drawn, &e),
                None => e.into(),
            })?;
        } else {
            self.scene.set_seed(seed);
            self.world = World::new(&self.scene)?;
        }
        Ok(())
    }

    /// A randomized HapticWall's warm start that left the true tip out of the contact band.
    fn starts_out_of_contact(&self) -> bool {
        let band = self.cfg.haptic.contact_band;
        let penetration = self
            .episode
            .last
            .and_then(|r| r.wall)
            .map(|w| w.true_penetration);
        penetration.is_some_and(|p| !(band[0]..=band[1]).contains(&p))
    }

    /// The scene of an episode with `seed`: `scene` itself, or (randomized) `base` with the
    /// setting drawn from `seed`, compiled (every value checked again).
    fn episode_scene(
        scene: &CompiledScene,
        base: Option<&Scene>,
        cfg: &TaskConfig,
        seed: u64,
    ) -> Result<(CompiledScene, Option<Setting>), TaskError> {
        let (Some(base), Some(ranges)) = (base, cfg.randomize.as_ref()) else {
            return Ok((scene.clone().with_seed(seed), None));
        };
        let (drawn, setting) = randomize::apply(base, cfg.kind, ranges, seed);
        let compiled = drawn
            .compile(scene.path())
            .map_err(|e| TaskError::Argument {
                field: "randomize",
                value: format!("the setting drawn for seed {seed}"),
                requirement: format!("a valid scene; {e}"),
            })?;
        Ok((compiled.with_seed(seed), Some(setting)))
    }

    /// What this episode drew (randomized tasks; `None`: the scene as written).
    pub fn setting(&self) -> Option<&Setting> {
        self.setting.as_ref()
    }

    /// Starts an episode on the world just built; `record`: with its recording (the episodes
    /// of `reset`, not the one a constructor prepares).
    fn start_episode(&mut self, record: bool) -> Result<(), TaskError> {
        self.episode = Self::placeholder(&self.world, &self.cfg, self.criterion)?;
        if let Some(dir) = self.cfg.record.clone().filter(|_| record) {
            let file = self.new_recording_file(&dir)?;
            let name = self.scene.name_or(&self.path);
            let text = toml::to_string(self.scene.scene()).unwrap_or_default();
            self.episode.recorder = Some(RrdRecorder::new(
                &RrdTarget::File(file),
                &name,
                &text,
                &self.world,
                RecordOptions::default(),
            )?);
        }
        self.episodes += u64::from(record);
        let warm = self.cfg.kind == TaskKind::HapticWall
            && (self.cfg.warm_start || self.cfg.scripted)
            && matches!(self.scene.agent, Some(AgentSection::Scripted(_)));
        if warm {
            self.warm_start()?;
        }
        let ep = &mut self.episode;
        ep.start_wrist = self.world.truth().wrist_world;
        if let Score::Circle(_) = ep.score {
            let e = self.estimate_error();
            let mut score = CircleScore::new(self.cfg.circle, e);
            if let Some(clearance) = self
                .setting
                .map(|s| s.tissue_clearance)
                .filter(|c| c.is_finite())
            {
                // The tissue lies `clearance` below where the tip starts.
                let truth = self.world.truth();
                let up =
                    nalgebra::Unit::new_normalize(Vector3::from(self.scene.incision.skin_normal));
                let depth = (truth.incision_world - truth.tip_world).dot(&up) + clearance;
                score = score.with_tissue(Tissue { up, depth });
            }
            self.episode.score = Score::Circle(score);
        }
        Ok(())
    }

    /// Runs the scene's scripted subject up to the start of its slide.
    fn warm_start(&mut self) -> Result<(), TaskError> {
        let limit = fulcrum_sim::run::steps_in(self.scene.duration.get(), self.world.dt());
        for _ in 0..limit {
            let report = self.world.step_with(&StepInput::default());
            self.record(&report)?;
            let fail = |reason: String| TaskError::WarmStart {
                scene: self.path.clone(),
                reason,
            };
            if let Some(q) = report.divergence() {
                return Err(fail(format!("the simulation diverged ({q})")));
            }
            let hand = report.hand.as_ref();
            if let Some(stop) = hand.and_then(|h| h.stop) {
                return Err(fail(format!("the subject stopped ({})", stop.name())));
            }
            self.episode.last = Some(report);
            if let Some(h) = hand
                && h.phase == HandPhase::Slide
            {
                self.episode.set_point = h.target_world.unwrap_or(report.truth.wrist_world);
                self.episode.tip_aim = self.aimed_tip(&self.episode.set_point);
                return Ok(());
            }
        }
        Err(TaskError::WarmStart {
            scene: self.path.clone(),
            reason: format!(
                "no slide within the scene's duration ({} s)",
                self.scene.duration
            ),
        })
    }

    /// The next free `<scene>-episode-<k>.rrd` of `dir`, claimed (created empty, never an
    /// existing file): envs sharing a folder, a pickled copy or another process never write
    /// over each other's episodes.
    fn new_recording_file(&mut self, dir: &Path) -> Result<PathBuf, TaskError> {
        let name = self.scene.name_or(&self.path);
        let folder = |e: std::io::Error| TaskError::Folder {
            folder: dir.to_owned(),
            message: e.to_string(),
        };
        for _ in 0..1_000_000 {
            let file = dir.join(format!("{name}-episode-{:04}.rrd", self.episodes));
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&file)
            {
                Ok(_) => return Ok(file),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => self.episodes += 1,
                Err(e) => return Err(folder(e)),
            }
        }
        Err(folder(std::io::Error::other(
            "a million recordings already",
        )))
    }

    fn record(&mut self, report: &StepReport) -> Result<(), TaskError> {
        if let Some(r) = self.episode.recorder.as_mut() {
            r.record(report, &self.world)?;
        }
        Ok(())
    }

    /// Closes the episode's recording, if any (done by [`TaskEnv::reset`] and on drop).
    pub fn finish_recording(&mut self) -> Result<(), TaskError> {
        if let Some(r) = self.episode.recorder.take() {
            r.finish()?;
        }
        Ok(())
    }

    fn estimate_error(&self) -> Option<f64> {
        let f = self
            .world
            .estimators()
            .outputs()
            .get(self.estimator)?
            .fulcrum_world?;
        Some((f - self.world.truth().incision_world).norm())
    }

    /// One env step with `action` (each component in [−1, 1]; clamped).
    pub fn step(&mut self, action: &[f64; 3]) -> Result<StepOutcome, TaskError> {
        let a = Vector3::from(action.map(|v| if v.is_nan() { 0.0 } else { v.clamp(-1.0, 1.0) }));
        if let Some(ending) = self.episode.ending {
            // Stepped after its end (Gymnasium leaves this undefined): nothing happens.
            return Ok(StepOutcome {
                terms: Terms::default(),
                terminated: true,
                truncated: false,
                ending: Some(ending),
            });
        }
        self.episode.command = match (self.cfg.kind, self.cfg.action) {
            (TaskKind::Circle, _) => a * self.cfg.max_offset,
            (_, ActionMode::Hand | ActionMode::Tip) => a * self.cfg.max_speed,
            (_, ActionMode::Force) => a * self.cfg.max_force,
        };
        let mut terms = Terms::default();
        let mut ending = None;
        for _ in 0..self.per_action {
            let (t, e) = self.physics_step()?;
            terms.add(&t);
            if e.is_some() {
                ending = e;
                break;
            }
        }
        let ep = &mut self.episode;
        ep.env_steps += 1;
        ep.terms = terms;
        ep.ending = ending;
        let truncated = ending.is_none() && ep.env_steps >= self.max_steps;
        Ok(StepOutcome {
            terms,
            terminated: ending.is_some(),
            truncated,
            ending,
        })
    }

    /// Where the tip is with the handle at `handle` and the shaft through the incision.
    fn aimed_tip(&self, handle: &Point3<f64>) -> Point3<f64> {
        let incision = self.world.truth().incision_world;
        let u = incision - handle;
        handle + u * (self.world.arm().instrument_length / u.norm().max(1e-9))
    }

    /// Where the handle must be for the shaft, through the incision, to put its tip at `tip`.
    fn handle_for(&self, tip: &Point3<f64>) -> Point3<f64> {
        let incision = self.world.truth().incision_world;
        let u = incision - tip;
        tip + u * (self.world.arm().instrument_length / u.norm().max(1e-9))
    }

    /// The hand's force this physics step (HapticWall).
    fn hand_force(&mut self) -> Vector3<f64> {
        let dt = self.world.dt();
        let wrist = self.world.truth().wrist_world;
        let v = self.world.handle_velocity_world();
        // The set point stays within the reach of the hand's strength (a leash).
        let reach = self.cfg.max_force / self.hand.stiffness;
        let leash = |p: Point3<f64>| {
            let off = p - wrist;
            if off.norm() > reach {
                wrist + off * (reach / off.norm())
            } else {
                p
            }
        };
        let (target, target_velocity) = match self.cfg.action {
            ActionMode::Force => return self.episode.response,
            ActionMode::Hand => {
                let ep = &mut self.episode;
                ep.set_point = leash(ep.set_point + ep.response * dt);
                (ep.set_point, ep.response)
            }
            ActionMode::Tip => {
                // The aim moves; the handle's target follows it through the incision. An aim
                // the hand cannot reach is pulled back to what the leashed handle reaches.
                let aim = self.episode.tip_aim + self.episode.response * dt;
                let wanted = self.handle_for(&aim);
                let target = leash(wanted);
                self.episode.tip_aim = if target == wanted {
                    aim
                } else {
                    self.aimed_tip(&target)
                };
                let previous = std::mem::replace(&mut self.episode.set_point, target);
                (target, (target - previous) / dt)
            }
        };
        let f = self.hand.force(&target, &target_velocity, &wrist, &v);
        let n = f.norm();
        if n > self.cfg.max_force {
            f * (self.cfg.max_force / n)
        } else {
            f
        }
    }

    /// What the hand (or the wrist target) does this physics step: the command through the
    /// response time's first-order lag (backward Euler: stable for any step), or the command.
    fn respond(&mut self) {
        let ep = &mut self.episode;
        ep.response = if self.cfg.response_time > 0.0 {
            let dt = self.world.dt();
            ep.response + (ep.command - ep.response) * (dt / (self.cfg.response_time + dt))
        } else {
            ep.command
        };
    }

    fn physics_step(&mut self) -> Result<(Terms, Option<Ending>), TaskError> {
        self.respond();
        let input = match self.cfg.kind {
            TaskKind::HapticWall if self.cfg.scripted => StepInput::default(),
            TaskKind::HapticWall => {
                let f = self.hand_force();
                StepInput {
                    hand_force_world: Some(f),
                    wrist_target_world: None,
                }
            }
            TaskKind::Circle => StepInput {
                hand_force_world: None,
                wrist_target_world: Some(self.episode.start_wrist + self.episode.response),
            },
        };
        let report = self.world.step_with(&input);
        self.record(&report)?;
        let hand_force = report.hand.map_or_else(Vector3::zeros, |h| h.force_world);
        self.episode.hand_force = hand_force;
        if report.divergence().is_some() {
            self.episode.last = Some(report);
            let failure = match self.cfg.kind {
                TaskKind::HapticWall => self.cfg.haptic.failure,
                TaskKind::Circle => self.cfg.circle.failure,
            };
            let terms = Terms {
                ending: failure,
                ..Terms::default()
            };
            return Ok((terms, Some(Ending::Diverged)));
        }
        let wall = report.wall.as_ref();
        let s = TrueStep {
            t: report.t,
            dt: self.world.dt(),
            tip_world: report.truth.tip_world,
            dir_world: report.truth.dir_world,
            incision_world: report.truth.incision_world,
            instrument_length: self.world.arm().instrument_length,
            penetration: wall.map_or(f64::NEG_INFINITY, |w| w.true_penetration),
            haptic_force_world: wall.map_or_else(Vector3::zeros, |w| w.haptic_force_world),
            hand_force_world: hand_force,
            wrist_above_skin: report.wrist_above_skin,
        };
        // The estimate's error is the circle's score; the haptic task has no use for it.
        let error = match self.episode.score {
            Score::Circle(_) => self.estimate_error(),
            Score::Haptic(_) => None,
        };
        self.episode.last = Some(report);
        let scripted_stop = report.hand.and_then(|h| h.stop);
        Ok(match &mut self.episode.score {
            Score::Haptic(score) => {
                let (mut terms, mut ending) = score.step(&s);
                // The scripted baseline ends where its subject stops.
                if ending.is_none()
                    && let Some(stop) = scripted_stop
                {
                    let e = scripted_ending(stop, score.contact_share(), &self.cfg.haptic);
                    terms.ending = if e.is_success() {
                        self.cfg.haptic.success
                    } else {
                        self.cfg.haptic.failure
                    };
                    ending = Some(e);
                }
                (terms, ending)
            }
            Score::Circle(score) => score.step(&s, error),
        })
    }

    /// Labels of the fulcrum estimates in the observation.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// Env steps of an episode.
    pub fn max_steps(&self) -> u64 {
        self.max_steps
    }

    /// Sets the env steps of an episode (Gymnasium's `make(…, max_episode_steps=n)`), in
    /// [1, 1e8].
    pub fn set_max_steps(&mut self, n: u64) -> Result<(), TaskError> {
        if !(1..=100_000_000).contains(&n) {
            return Err(argument("max_episode_steps", n as f64, "in [1, 1e8]"));
        }
        self.max_steps = n;
        Ok(())
    }

    /// The settings the env was made with (every default filled in).
    pub fn config(&self) -> &TaskConfig {
        &self.cfg
    }

    /// Physics steps per env step.
    pub fn physics_steps_per_action(&self) -> u64 {
        self.per_action
    }

    /// What `info` holds after the last step.
    pub fn info(&self) -> TaskInfo {
        let truth = self.world.truth();
        let ep = &self.episode;
        let over = ep.ending.is_some() || ep.env_steps >= self.max_steps;
        let (penetration, slid, share, vibration, error) = match &ep.score {
            Score::Haptic(s) => (
                self.world
                    .virtual_wall()
                    .map_or(f64::NAN, |w| w.penetration(&truth.tip_world)),
                s.slid(),
                s.contact_share(),
                s.vibration().unwrap_or(0.0),
                f64::NAN,
            ),
            Score::Circle(s) => (f64::NAN, f64::NAN, f64::NAN, f64::NAN, s.error()),
        };
        TaskInfo {
            t: self.world.steps() as f64 * self.world.dt(),
            env_steps: ep.env_steps,
            true_tip: truth.tip_world.into(),
            true_fulcrum: truth.incision_world.into(),
            true_wrist: truth.wrist_world.into(),
            insertion_depth: truth.insertion_depth(),
            penetration,
            slid,
            contact_share: share,
            vibration,
            error,
            body_wall_force: ep.last.map_or(0.0, |r| r.body_wall_force_world.norm()),
            hand_force: ep.hand_force.into(),
            terms: ep.terms,
            ending: ep.ending,
            over,
            // Judged on the state, not on who ends the episode: Gymnasium's TimeLimit (through
            // `gym.make`) truncates an episode that this env, built with 1e8 steps, would not.
            is_success: match &ep.score {
                Score::Haptic(_) => ep.ending.is_some_and(Ending::is_success),
                Score::Circle(s) => ep.ending.is_none() && s.succeeded(),
            },
        }
    }
}

/// A drawn setting the world cannot be built in (ranges that fit each field alone, but not
/// together: an unreachable start), naming the seed and the values drawn.
fn drawn_error(seed: u64, drawn: &Setting, e: &dyn std::fmt::Display) -> TaskError {
    let values = Setting::NAMES
        .iter()
        .zip(drawn.values())
        .filter(|(_, v)| !v.is_nan())
        .map(|(n, v)| format!("{n} = {}", fulcrum_sim::scene::number_text(v)))
        .collect::<Vec<_>>()
        .join(", ");
    TaskError::Argument {
        field: "randomize",
        value: format!("the setting drawn for seed {seed} ({values})"),
        requirement: format!("a scene the world can be built in; {e}"),
    }
}

/// How the scripted baseline's episode ends where its subject stops.
fn scripted_ending(stop: StopReason, contact_share: f64, rewards: &HapticRewards) -> Ending {
    match stop {
        StopReason::FullyInserted if contact_share >= rewards.contact_share => Ending::Success,
        StopReason::FullyInserted => Ending::OutOfContact,
        _ => Ending::Unsafe,
    }
}

impl Drop for TaskEnv {
    fn drop(&mut self) {
        let _ = self.finish_recording();
    }
}

/// The state reported in `info` after a step (SI, world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskInfo {
    /// Simulated time, s.
    pub t: f64,
    /// Env steps of the episode so far.
    pub env_steps: u64,
    /// True tip, m.
    pub true_tip: [f64; 3],
    /// True fulcrum (incision), m.
    pub true_fulcrum: [f64; 3],
    /// True wrist, m.
    pub true_wrist: [f64; 3],
    /// Signed insertion depth along the shaft, m.
    pub insertion_depth: f64,
    /// HapticWall: true penetration into the wall, m (NaN otherwise).
    pub penetration: f64,
    /// HapticWall: new ground slid in soft contact, m.
    pub slid: f64,
    /// HapticWall: the share of the reach slid in soft contact.
    pub contact_share: f64,
    /// HapticWall: the vibration measure felt at the handle, N.
    pub vibration: f64,
    /// FulcrumCircle: the scored estimate's error, m (capped).
    pub error: f64,
    /// The body wall's force on the instrument at the incision, N (its magnitude).
    pub body_wall_force: f64,
    /// The hand's force on the handle, N.
    pub hand_force: [f64; 3],
    /// The last step's reward by term.
    pub terms: Terms,
    /// How the episode ended, if it has.
    pub ending: Option<Ending>,
    /// The episode is over: ended, or at its length.
    pub over: bool,
    /// An episode ending here reached the task's goal (HapticWall: it ended in success;
    /// FulcrumCircle: it has not ended in failure and the estimate is within `success_error`
    /// now). The same on every step whatever truncates the episode: this env at its
    /// `max_steps`, Gymnasium's `TimeLimit`, or the caller.
    pub is_success: bool,
}
