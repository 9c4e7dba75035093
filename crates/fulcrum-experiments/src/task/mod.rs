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

mod config;
mod episode;
mod hand;
mod info;
mod observation;
pub mod randomize;
mod recording;
pub mod score;

use config::argument;
pub use config::{ActionMode, TaskConfig, TaskError, TaskKind};
use episode::drawn_error;
pub use info::TaskInfo;

pub use observation::ObservationUnits;
pub use randomize::{Ranges, Setting};

pub use score::{
    CircleRewards, CircleScore, Ending, HapticRewards, HapticScore, Terms, Tissue, TrueStep,
    withdrawn,
};

use fulcrum_record::RrdRecorder;
use fulcrum_sim::agent::{Impedance, StopCriterion, StopReason, Subject};
use fulcrum_sim::scene::{AgentSection, CompiledScene, Scene};
use fulcrum_sim::world::{StepInput, StepReport, World};
use nalgebra::{Point3, Vector3};
use std::path::PathBuf;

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
            r.check().map_err(TaskError::Ranges)?;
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
        let estimator = Self::chosen_estimator(&cfg, &labels)?;
        Self::check_scene(&cfg, &scene, &world)?;
        let (subject, criterion) = match &scene.agent {
            Some(AgentSection::Scripted(s)) => (s.subject, s.stop),
            _ => (Subject::default(), StopCriterion::default()),
        };
        let hand = Impedance {
            stiffness: subject.stiffness,
            damping: subject.damping,
        };
        let tips = world.estimators().tip_labels().count();
        let (scales, bounds) = observation::scales_and_bounds(&cfg, labels.len(), tips);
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

    /// The index among the scene's `labels` of the fulcrum estimate `cfg.estimator` names: the
    /// first when it names none, an error when it names one the scene lacks.
    fn chosen_estimator(cfg: &TaskConfig, labels: &[String]) -> Result<usize, TaskError> {
        match &cfg.estimator {
            None => Ok(0),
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
                }),
        }
    }

    /// Whether the scene has what the task needs: a virtual wall for HapticWall, a scripted
    /// agent for the scripted baseline.
    fn check_scene(
        cfg: &TaskConfig,
        scene: &CompiledScene,
        world: &World,
    ) -> Result<(), TaskError> {
        if cfg.kind == TaskKind::HapticWall && world.virtual_wall().is_none() {
            return Err(TaskError::Argument {
                field: "scene",
                value: scene.path().display().to_string(),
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
        Ok(())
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
            let failure = match &mut self.episode.score {
                Score::Haptic(h) => h.ending_term(Ending::Diverged),
                Score::Circle(c) => c.failure(),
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
                    terms.ending = score.ending_term(e);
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
