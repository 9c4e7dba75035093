//! The experiment's design: parameters, subjects drawn around the scene's, the trial plan.

use crate::ExperimentError;
use crate::stats::run_seed;
use fulcrum_estimation::{FILTERED_TIP, RAW_TIP, REFINED_SUFFIX};
use fulcrum_sim::agent::{StopCriterion, Subject};
use fulcrum_sim::scene::{AgentSection, CompiledScene, Scene};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The experiment's design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HapticParams {
    /// The base scene: robot, wall, the nominal subject (default: `scenes/haptic-wall.toml`).
    pub scene: PathBuf,
    /// The tip estimates compared (default: the six of Sec. V-D, labels of the scene's bank).
    pub tips: Vec<String>,
    /// Number of subjects (default: 5, as in the paper).
    pub subjects: usize,
    /// Repetitions per subject and tip (default: 2, as in the paper).
    pub repetitions: usize,
    /// Base seed of the subjects, the presentation orders and the sensor noise (default: 2018).
    pub seed: u64,
    /// Relative spread of the subjects' parameters around the scene's subject: each of
    /// stiffness, damping, reaction delay, tremor, sliding speed, pressing depth and vibration
    /// threshold is scaled by a factor drawn uniformly in `[1 − spread, 1 + spread]`
    /// (default: 0.25).
    pub spread: f64,
    /// Width of the distance bins of the penetration profile, m (default: 0.01).
    pub bin: f64,
}

impl Default for HapticParams {
    fn default() -> Self {
        Self {
            scene: PathBuf::from("scenes/haptic-wall.toml"),
            tips: six_tips("dong", "ekf"),
            subjects: 5,
            repetitions: 2,
            seed: 2018,
            spread: 0.25,
            bin: 0.01,
        }
    }
}

/// The six tips of Sec. V-D for a Dong and an EKF label: raw, filtered, Dong, Dong refined,
/// EKF, EKF refined.
pub fn six_tips(dong: &str, ekf: &str) -> Vec<String> {
    vec![
        RAW_TIP.into(),
        FILTERED_TIP.into(),
        dong.into(),
        format!("{dong}{REFINED_SUFFIX}"),
        ekf.into(),
        format!("{ekf}{REFINED_SUFFIX}"),
    ]
}

/// One simulated subject.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SubjectDraw {
    /// 0-based.
    pub index: usize,
    /// The hand.
    pub subject: Subject,
    /// When they stop.
    pub stop: StopCriterion,
}

/// `n` subjects around `base` (see [`HapticParams::spread`]), from `seed`.
pub fn draw_subjects(
    base: &Subject,
    stop: &StopCriterion,
    n: usize,
    spread: f64,
    seed: u64,
) -> Vec<SubjectDraw> {
    (0..n)
        .map(|index| {
            let mut rng = ChaCha8Rng::seed_from_u64(run_seed(seed, index, usize::MAX));
            let mut f = || {
                if spread > 0.0 {
                    1.0 + rng.random_range(-spread..spread)
                } else {
                    1.0
                }
            };
            let subject = Subject {
                stiffness: base.stiffness * f(),
                damping: base.damping * f(),
                reaction_delay: base.reaction_delay * f(),
                tremor_amplitude: base.tremor_amplitude * f(),
                slide_speed: base.slide_speed * f(),
                press_depth: base.press_depth * f(),
                ..*base
            };
            let stop = StopCriterion {
                threshold: stop.threshold * f(),
                ..*stop
            };
            SubjectDraw {
                index,
                subject,
                stop,
            }
        })
        .collect()
}

/// One trial: a subject does the task once with one tip estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Position in the subject's session (0-based), in the seeded random presentation order.
    pub order: usize,
    /// Subject index.
    pub subject: usize,
    /// Repetition index.
    pub repetition: usize,
    /// The tip estimate the wall is rendered at.
    pub tip: String,
    /// Seed of the run (sensor noise and tremor): the same for a subject's repetition across
    /// tips, so the tips are compared on the same hand and the same noise.
    pub seed: u64,
}

/// Every trial, subject by subject, each subject's trials in a seeded random order (as the
/// paper presented the methods). Simulated subjects do not learn, so the order is recorded but
/// does not change a trial's outcome.
pub fn trial_plan(params: &HapticParams) -> Vec<Trial> {
    let mut plan = Vec::new();
    for subject in 0..params.subjects {
        let mut session: Vec<(usize, &String)> = (0..params.repetitions)
            .flat_map(|rep| params.tips.iter().map(move |t| (rep, t)))
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(run_seed(params.seed, subject, usize::MAX - 1));
        session.shuffle(&mut rng);
        for (order, (repetition, tip)) in session.into_iter().enumerate() {
            plan.push(Trial {
                order,
                subject,
                repetition,
                tip: tip.clone(),
                seed: run_seed(params.seed, subject, repetition),
            });
        }
    }
    plan
}

impl HapticParams {
    /// Checks the design and reads the base scene (which must have a scripted hand and a wall).
    pub fn base_scene(&self) -> Result<(CompiledScene, Subject, StopCriterion), ExperimentError> {
        if self.subjects == 0 {
            return Err(ExperimentError::param("--subjects", 0, "≥ 1"));
        }
        if self.repetitions == 0 {
            return Err(ExperimentError::param("--repetitions", 0, "≥ 1"));
        }
        if !(0.0..1.0).contains(&self.spread) {
            return Err(ExperimentError::param("spread", self.spread, "in [0, 1)"));
        }
        if !(self.bin > 0.0 && self.bin.is_finite()) {
            return Err(ExperimentError::param("bin", self.bin, "> 0 m"));
        }
        if self.tips.is_empty() {
            return Err(ExperimentError::param(
                "tips",
                "[]",
                "at least one tip label",
            ));
        }
        let scene = Scene::load(&self.scene).map_err(|e| ExperimentError::Scene(e.into()))?;
        let Some(AgentSection::Scripted(scripted)) = &scene.agent else {
            return Err(ExperimentError::param(
                &format!("{}: agent.kind", self.scene.display()),
                "not scripted",
                "a scene with a scripted [agent] and a [virtual_wall]",
            ));
        };
        let (subject, stop) = (scripted.subject, scripted.stop);
        // Every tip label must name a tip of the scene's bank (built as the scene's worlds build
        // it: at its instrument length and its 1/dt).
        let bank = scene
            .build_estimators(scene.path())
            .map_err(|e| ExperimentError::Scene(e.into()))?;
        for t in &self.tips {
            if bank.tip_selector(t).is_none() {
                return Err(ExperimentError::param(
                    "tips",
                    t,
                    "a tip label of the scene's estimators (raw, filtered, or an estimator label)",
                ));
            }
        }
        Ok((scene, subject, stop))
    }
}

/// The scene of one trial.
pub(crate) fn trial_scene(base: &Scene, trial: &Trial, draw: &SubjectDraw) -> Scene {
    let mut scene = base.clone();
    scene.seed = trial.seed;
    if let Some(w) = scene.virtual_wall.as_mut() {
        w.tip = trial.tip.clone();
    }
    if let Some(AgentSection::Scripted(scripted)) = scene.agent.as_mut() {
        scripted.subject = draw.subject;
        scripted.stop = draw.stop;
    }
    scene
}
