//! The haptic virtual-wall experiment of Sec. V-D (Fig. 3e–f): simulated subjects slide the tip
//! over a wall the robot renders at one of six tip estimates, and stop when fully inserted or
//! when the contact feels unsafe.

use crate::ExperimentError;
use crate::kinematic::run_seed;
use crate::observers::SlideTracker;
use crate::output::OutputOptions;
use crate::output::write_rows;
use crate::plot::{plot_boxes, plot_lines};
use crate::replay::write_toml;
use fulcrum_estimation::{FILTERED_TIP, RAW_TIP, REFINED_SUFFIX};
use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::agent::{StopCriterion, StopReason, Subject};
use fulcrum_sim::run::{Flow, Observer, Runner};
use fulcrum_sim::scene::{AgentSection, Scene};
use fulcrum_sim::world::{StepReport, World};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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

/// What one trial gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRow {
    /// Position in the subject's session.
    pub order: usize,
    /// Subject index.
    pub subject: usize,
    /// Repetition index.
    pub repetition: usize,
    /// Tip estimate.
    pub tip: String,
    /// Run seed.
    pub seed: u64,
    /// `fully-inserted`, `unsafe`, or `timeout` (the scene's duration ran out).
    pub stop: String,
    /// Vibration measure when the subject stopped as unsafe (NaN otherwise).
    pub stop_vibration: f64,
    /// Time sliding, s.
    pub slide_time_s: f64,
    /// Distance the true tip travelled over the wall, m (Fig. 3e).
    pub distance_m: f64,
    /// Mean true penetration while sliding, m (positive inside the wall).
    pub penetration_mean_m: f64,
    /// Largest true penetration while sliding, m.
    pub penetration_max_m: f64,
}

/// Mean true penetration over one distance bin of one trial (Fig. 3f).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileRow {
    /// Subject index.
    pub subject: usize,
    /// Repetition index.
    pub repetition: usize,
    /// Tip estimate.
    pub tip: String,
    /// Centre of the distance bin, m.
    pub distance_m: f64,
    /// Mean true penetration over the bin, m (positive inside the wall).
    pub penetration_m: f64,
}

/// The experiment's results.
#[derive(Debug, Clone, PartialEq)]
pub struct HapticResult {
    /// The design.
    pub params: HapticParams,
    /// The subjects.
    pub subjects: Vec<SubjectDraw>,
    /// One row per trial, in plan order.
    pub trials: Vec<TrialRow>,
    /// Penetration profiles, trial by trial.
    pub profiles: Vec<ProfileRow>,
}

impl HapticResult {
    /// Distances travelled with `tip`, m.
    pub fn distances(&self, tip: &str) -> Vec<f64> {
        self.trials
            .iter()
            .filter(|t| t.tip == tip)
            .map(|t| t.distance_m)
            .collect()
    }

    /// Median distance travelled with `tip`, m.
    pub fn median_distance(&self, tip: &str) -> f64 {
        median(self.distances(tip))
    }

    /// Mean true penetration against distance for `tip`, over every trial that reached each
    /// bin: `(bin centre, mean, trials)`.
    pub fn penetration_curve(&self, tip: &str) -> Vec<(f64, f64, usize)> {
        let mut bins: std::collections::BTreeMap<u64, (f64, f64, usize)> = Default::default();
        for p in self.profiles.iter().filter(|p| p.tip == tip) {
            let key = (p.distance_m / self.params.bin).floor() as u64;
            let e = bins.entry(key).or_insert((p.distance_m, 0.0, 0));
            e.1 += p.penetration_m;
            e.2 += 1;
        }
        bins.into_values()
            .map(|(d, sum, n)| (d, sum / n as f64, n))
            .collect()
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| !x.is_nan());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

impl HapticParams {
    /// Checks the design and reads the base scene (which must have a scripted hand and a wall).
    pub fn base_scene(&self) -> Result<(Scene, Subject, StopCriterion), ExperimentError> {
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
        let Some(AgentSection::Scripted { subject, stop, .. }) = &scene.agent else {
            return Err(ExperimentError::param(
                &format!("{}: agent.kind", self.scene.display()),
                "not scripted",
                "a scene with a scripted [agent] and a [virtual_wall]",
            ));
        };
        let (subject, stop) = (*subject, *stop);
        // Every tip label must name a tip of the scene's bank: check by building one world.
        let bank = scene.estimators.build()?;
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
fn trial_scene(base: &Scene, trial: &Trial, draw: &SubjectDraw) -> Scene {
    let mut scene = base.clone();
    scene.seed = trial.seed;
    if let Some(w) = scene.virtual_wall.as_mut() {
        w.tip = trial.tip.clone();
    }
    if let Some(AgentSection::Scripted { subject, stop, .. }) = scene.agent.as_mut() {
        *subject = draw.subject;
        *stop = draw.stop;
    }
    scene
}

/// Penetration of the true tip while sliding, binned by the distance slid.
struct TrialObserver {
    tracker: SlideTracker,
    bin: f64,
    sum: f64,
    max: f64,
    n: u64,
    slide_steps: u64,
    bins: Vec<(f64, u64)>,
}

impl Observer<ExperimentError> for TrialObserver {
    fn step(&mut self, r: &StepReport, _world: &World) -> Result<Flow, ExperimentError> {
        let (Some(h), Some(w)) = (r.hand, r.wall) else {
            return Ok(Flow::Continue);
        };
        if let Some(d) = self.tracker.update(h.phase, &r.truth.tip_world) {
            self.slide_steps += 1;
            let p = w.true_penetration;
            self.sum += p;
            self.max = self.max.max(p);
            self.n += 1;
            let k = (d / self.bin).floor() as usize;
            if self.bins.len() <= k {
                self.bins.resize(k + 1, (0.0, 0));
            }
            self.bins[k].0 += p;
            self.bins[k].1 += 1;
        }
        Ok(Flow::Continue)
    }
}

fn run_trial(
    scene: &Scene,
    scene_path: &Path,
    trial: &Trial,
    bin: f64,
    rrd: Option<PathBuf>,
) -> Result<(TrialRow, Vec<ProfileRow>), ExperimentError> {
    let mut world = World::new(scene, scene_path).map_err(ExperimentError::Scene)?;
    let mut recorder = match rrd {
        Some(path) => {
            let text = toml::to_string(scene).map_err(|e| ExperimentError::Toml {
                path: path.clone(),
                message: e.to_string(),
            })?;
            Some(RrdRecorder::new(
                &RrdTarget::File(path),
                &trial_name(trial),
                &text,
                &world,
                RecordOptions::default(),
            )?)
        }
        None => None,
    };
    let normal = world
        .virtual_wall()
        .map(|w| w.normal_world)
        .ok_or_else(|| ExperimentError::param("virtual_wall", "none", "a [virtual_wall]"))?;
    let mut trial_obs = TrialObserver {
        tracker: SlideTracker::new(normal),
        bin,
        sum: 0.0,
        max: f64::NEG_INFINITY,
        n: 0,
        slide_steps: 0,
        bins: Vec::new(),
    };
    let mut observers: Vec<&mut dyn Observer<ExperimentError>> = vec![&mut trial_obs];
    if let Some(rec) = recorder.as_mut() {
        observers.push(rec);
    }
    let outcome = Runner::for_duration(&world, scene.duration).run(&mut world, &mut observers)?;
    let stop = outcome.hand_stop().map(|(r, _)| r);
    let TrialObserver {
        tracker,
        sum,
        max,
        n,
        slide_steps,
        bins,
        ..
    } = trial_obs;
    let profile = bins
        .iter()
        .enumerate()
        .filter(|(_, (_, c))| *c > 0)
        .map(|(k, (s, c))| ProfileRow {
            subject: trial.subject,
            repetition: trial.repetition,
            tip: trial.tip.clone(),
            distance_m: (k as f64 + 0.5) * bin,
            penetration_m: s / *c as f64,
        })
        .collect();
    let row = TrialRow {
        order: trial.order,
        subject: trial.subject,
        repetition: trial.repetition,
        tip: trial.tip.clone(),
        seed: trial.seed,
        stop: stop.map_or("timeout", |s| s.name()).to_string(),
        stop_vibration: match stop {
            Some(StopReason::Unsafe { value, .. }) => value,
            _ => f64::NAN,
        },
        slide_time_s: slide_steps as f64 * scene.dt,
        distance_m: tracker.distance().unwrap_or(0.0),
        penetration_mean_m: if n > 0 { sum / n as f64 } else { f64::NAN },
        penetration_max_m: if n > 0 { max } else { f64::NAN },
    };
    Ok((row, profile))
}

/// File name of a trial's recording (without extension).
fn trial_name(t: &Trial) -> String {
    format!(
        "haptic_{}_S{:02}_R{:02}",
        t.tip.replace('+', "-"),
        t.subject,
        t.repetition
    )
}

/// Runs every trial of `params` (in parallel; the results do not depend on the thread count),
/// calling `progress` after each. With `out`, writes `haptic_trials.csv`,
/// `haptic_penetration.csv`, `haptic_subjects.csv`, `params.toml`, and with `out.plots`
/// `fig3e.png` and `fig3f.png`; with `out.rrd`, the recording of each trial of the subjects
/// `out.traces` selects (`runs/haptic_<tip>_S<subject>_R<repetition>.rrd`).
pub fn run_haptic_wall(
    params: &HapticParams,
    out: Option<&OutputOptions>,
    progress: impl Fn() + Sync,
) -> Result<HapticResult, ExperimentError> {
    let (scene, subject, stop) = params.base_scene()?;
    if let Some(o) = out {
        o.prepare()?;
    }
    let subjects = draw_subjects(&subject, &stop, params.subjects, params.spread, params.seed);
    let plan = trial_plan(params);
    let results: Vec<(TrialRow, Vec<ProfileRow>)> = plan
        .par_iter()
        .map(|trial| {
            let s = trial_scene(&scene, trial, &subjects[trial.subject]);
            let rrd = out
                .filter(|o| o.rrd && o.traces.wants(trial.subject))
                .map(|o| o.runs_dir().join(format!("{}.rrd", trial_name(trial))));
            let r = run_trial(&s, &params.scene, trial, params.bin, rrd);
            progress();
            r
        })
        .collect::<Result<_, _>>()?;
    let (trials, profiles): (Vec<_>, Vec<_>) = results.into_iter().unzip();
    let result = HapticResult {
        params: params.clone(),
        subjects,
        trials,
        profiles: profiles.into_iter().flatten().collect(),
    };
    if let Some(o) = out {
        write_outputs(&result, &o.dir, o.plots)?;
    }
    Ok(result)
}

#[derive(Serialize)]
struct SubjectRow {
    subject: usize,
    stiffness: f64,
    damping: f64,
    reaction_delay_s: f64,
    tremor_amplitude_n: f64,
    slide_speed_m_s: f64,
    press_depth_m: f64,
    stop_threshold: f64,
}

fn write_outputs(result: &HapticResult, dir: &Path, plots: bool) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(ExperimentError::io(dir))?;
    write_toml(&dir.join("params.toml"), &result.params)?;
    write_rows(&dir.join("haptic_trials.csv"), &result.trials)?;
    write_rows(&dir.join("haptic_penetration.csv"), &result.profiles)?;
    let subjects: Vec<SubjectRow> = result
        .subjects
        .iter()
        .map(|s| SubjectRow {
            subject: s.index,
            stiffness: s.subject.stiffness,
            damping: s.subject.damping,
            reaction_delay_s: s.subject.reaction_delay,
            tremor_amplitude_n: s.subject.tremor_amplitude,
            slide_speed_m_s: s.subject.slide_speed,
            press_depth_m: s.subject.press_depth,
            stop_threshold: s.stop.threshold,
        })
        .collect();
    write_rows(&dir.join("haptic_subjects.csv"), &subjects)?;
    if !plots {
        return Ok(());
    }
    let tips = &result.params.tips;
    let groups: Vec<(&str, Vec<f64>)> = tips
        .iter()
        .map(|t| (t.as_str(), result.distances(t)))
        .collect();
    plot_boxes(
        &dir.join("fig3e.png"),
        "Fig. 3e: distance travelled over the wall before stopping",
        "distance travelled [mm]",
        &groups,
    )?;
    let curves: Vec<(&str, Vec<(f64, f64)>)> = tips
        .iter()
        .map(|t| {
            // Bins reached by fewer than half the trials are one subject's last moments.
            let trials = result.trials.iter().filter(|r| &r.tip == t).count();
            let c = result.penetration_curve(t);
            let points = c
                .into_iter()
                .filter(|&(_, _, n)| 2 * n >= trials)
                .map(|(d, m, _)| (d, m))
                .collect();
            (t.as_str(), points)
        })
        .collect();
    plot_lines(
        &dir.join("fig3f.png"),
        "Fig. 3f: true tip penetration into the wall",
        "distance travelled [mm]",
        "penetration [mm] (negative: above the wall)",
        1e3,
        &curves,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn every_subject_does_every_tip_and_repetition_once_in_a_seeded_order() {
        let p = HapticParams::default();
        let plan = trial_plan(&p);
        assert_eq!(plan.len(), 5 * 2 * 6);
        for s in 0..5 {
            let mine: Vec<&Trial> = plan.iter().filter(|t| t.subject == s).collect();
            let mut pairs: Vec<(usize, &str)> = mine
                .iter()
                .map(|t| (t.repetition, t.tip.as_str()))
                .collect();
            pairs.sort();
            pairs.dedup();
            assert_eq!(pairs.len(), 12, "subject {s}");
            assert_eq!(
                mine.iter().map(|t| t.order).collect::<Vec<_>>(),
                (0..12).collect::<Vec<_>>()
            );
            // Paired: one seed per (subject, repetition), whatever the tip.
            for rep in 0..2 {
                let seeds: BTreeSet<u64> = mine
                    .iter()
                    .filter(|t| t.repetition == rep)
                    .map(|t| t.seed)
                    .collect();
                assert_eq!(seeds.len(), 1);
            }
        }
        // Shuffled (not the tip order), and the same shuffle every time.
        let first: Vec<&str> = plan.iter().take(6).map(|t| t.tip.as_str()).collect();
        assert_ne!(first, p.tips.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(plan, trial_plan(&p));
    }

    #[test]
    fn subjects_stay_within_the_spread() {
        let base = Subject::default();
        let stop = StopCriterion::default();
        let subjects = draw_subjects(&base, &stop, 50, 0.25, 7);
        for s in &subjects {
            for (v, b) in [
                (s.subject.stiffness, base.stiffness),
                (s.subject.reaction_delay, base.reaction_delay),
                (s.subject.slide_speed, base.slide_speed),
                (s.stop.threshold, stop.threshold),
            ] {
                assert!(v >= 0.75 * b && v <= 1.25 * b, "{v} vs {b}");
            }
        }
        assert_ne!(subjects[0].subject, subjects[1].subject);
        assert_eq!(subjects, draw_subjects(&base, &stop, 50, 0.25, 7));
        let same = draw_subjects(&base, &stop, 3, 0.0, 7);
        assert!(same.iter().all(|s| s.subject == base));
    }
}
