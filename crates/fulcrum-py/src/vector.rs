//! The Gymnasium environments' engine side: one task world per environment (observation,
//! reward, termination computed in Rust, one call per step), and N of them stepped in parallel
//! inside Rust for the vector environment. The Python classes in `fulcrum.envs` wrap these.
//!
//! Observation (both tasks), world frame, SI: the measured wrist `p~` (3), the measured
//! direction `i~` (3), every fulcrum estimate (3 each, the scene's `[estimators]` order), every
//! tip estimate (3 each: raw, filtered, then one per fulcrum estimate), then a validity mask: 1
//! for the sample and each estimate when present, 0 when missing (its values are then 0).

use crate::errors::{bad_argument, world_error};
use crate::scene::PyScene;
use fulcrum_experiments::spin_pool::SpinPool;
use fulcrum_sim::agent::{Gesture, StopCriterion, VibrationMonitor};
use fulcrum_sim::run::Runner;
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::{StepInput, StepReport, World};
use nalgebra::{Point3, Vector3};
use numpy::{PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Which task an environment poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum TaskKind {
    /// `fulcrum/HapticWall-v0`: the action is the hand's force on the handle.
    HapticWall,
    /// `fulcrum/FulcrumCircle-v0`: the action is the wrist target (offset from the start wrist).
    Circle,
}

/// Reward weights and limits of a task (documented in `fulcrum.envs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TaskParams {
    pub kind: TaskKind,
    /// Bound of each action component: N (haptic wall) or m (circle).
    pub action_bound: f64,
    /// Haptic wall: reward per mm of progress of the true tip over the wall.
    pub progress_per_mm: f64,
    /// Haptic wall: penalty per mm of true penetration, per step.
    pub penetration_per_mm: f64,
    /// Penalty when the episode ends unsafely (vibration, divergence, breakthrough).
    pub unsafe_penalty: f64,
    /// Circle: the estimate whose error is the reward (index into the fulcrum outputs).
    pub estimator: usize,
}

/// The state of one task episode.
struct Episode {
    start_tip: Point3<f64>,
    progress: f64,
    monitor: Option<VibrationMonitor>,
    contact_since: Option<f64>,
    start_wrist: Point3<f64>,
    /// The unsafe-vibration criterion (the scripted subject's default).
    criterion: StopCriterion,
}

/// Why an episode ended.
fn stop_name(s: Stop) -> &'static str {
    match s {
        Stop::FullyInserted => "fully-inserted",
        Stop::Unsafe => "unsafe",
        Stop::Breakthrough => "breakthrough",
        Stop::Diverged => "diverged",
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stop {
    FullyInserted,
    Unsafe,
    Breakthrough,
    Diverged,
}

/// True penetration beyond which the wall counts as broken through, m.
const BREAKTHROUGH: f64 = 0.01;
// The unsafe-vibration stop and full insertion are the scripted subject's own defaults
// (`StopCriterion::default()`, `Gesture::default().min_outside`): one definition for both.

/// One environment: a world of the task's scene and its episode.
pub(crate) struct EnvCore {
    scene: Scene,
    path: PathBuf,
    params: TaskParams,
    world: World,
    episode: Episode,
    max_steps: u64,
    /// Observation length.
    pub dim: usize,
    last: Option<StepReport>,
    stop: Option<Stop>,
    penetration: f64,
}

fn episode(world: &World, params: &TaskParams) -> Result<Episode, String> {
    let criterion = StopCriterion::default();
    let monitor = match params.kind {
        TaskKind::HapticWall => Some(
            VibrationMonitor::new(
                criterion.band_hz[0],
                criterion.band_hz[1],
                criterion.window,
                1.0 / world.dt(),
            )
            .map_err(|e| e.to_string())?,
        ),
        TaskKind::Circle => None,
    };
    Ok(Episode {
        start_tip: world.truth().tip_world,
        progress: 0.0,
        monitor,
        contact_since: None,
        start_wrist: world.truth().wrist_world,
        criterion,
    })
}

impl EnvCore {
    pub(crate) fn new(
        scene: &Scene,
        path: &Path,
        params: TaskParams,
        seed: u64,
    ) -> Result<Self, fulcrum_sim::world::WorldError> {
        let mut scene = scene.clone();
        scene.seed = seed;
        let world = World::new(&scene, path)?;
        let max_steps = Runner::for_duration(&world, scene.duration).steps();
        let bank = world.estimators();
        let (f, t) = (bank.outputs().len(), bank.tip_labels().count());
        let dim = 6 + 3 * f + 3 * t + 1 + f + t;
        let episode = episode(&world, &params).map_err(|message| {
            fulcrum_sim::world::WorldError::Scene(fulcrum_sim::scene::SceneError::Parse {
                path: path.to_owned(),
                message,
            })
        })?;
        Ok(Self {
            scene,
            path: path.to_owned(),
            params,
            world,
            episode,
            max_steps,
            dim,
            last: None,
            stop: None,
            penetration: 0.0,
        })
    }

    pub(crate) fn reset(&mut self, seed: u64) -> Result<(), fulcrum_sim::world::WorldError> {
        *self = Self::new(&self.scene, &self.path, self.params, seed)?;
        Ok(())
    }

    /// Writes the observation into `out` (length [`EnvCore::dim`]).
    pub(crate) fn observe(&self, out: &mut [f64]) {
        let bank = self.world.estimators();
        let sample = self.last.as_ref().map(|r| r.sample);
        let valid = sample.is_some_and(|s| {
            s.p_world
                .iter()
                .chain(s.dir_world.iter())
                .all(|v| v.is_finite())
        });
        let (p, i) = match (valid, sample) {
            (true, Some(s)) => (s.p_world, s.dir_world),
            // Before the first step or on a dropped sample: the last measured pose is what the
            // controller sees; report zeros and a 0 in the mask.
            _ => (Vector3::zeros(), Vector3::zeros()),
        };
        // Values from the front, the mask (one flag per value group) from `mask_at` on.
        let groups = 1 + bank.outputs().len() + bank.tip_labels().count();
        let mut mask_at = self.dim - groups;
        let flag = |present: bool| if present { 1.0 } else { 0.0 };
        out[..3].copy_from_slice(p.as_slice());
        out[3..6].copy_from_slice(i.as_slice());
        out[mask_at] = flag(valid);
        mask_at += 1;
        let points = bank
            .outputs()
            .iter()
            .map(|o| o.fulcrum_world)
            .chain(bank.tips().map(|(_, t)| t));
        for (g, q) in points.enumerate() {
            let v = q.map_or([0.0; 3], |q| [q.x, q.y, q.z]);
            out[6 + 3 * g..9 + 3 * g].copy_from_slice(&v);
            out[mask_at + g] = flag(q.is_some());
        }
    }

    /// One step with `action`; returns (reward, terminated, truncated).
    pub(crate) fn step(&mut self, action: &[f64; 3]) -> (f64, bool, bool) {
        let b = self.params.action_bound;
        let a = Vector3::from(action.map(|v| v.clamp(-b, b)));
        let input = match self.params.kind {
            TaskKind::HapticWall => StepInput {
                hand_force_world: Some(a),
                wrist_target_world: None,
            },
            TaskKind::Circle => StepInput {
                hand_force_world: None,
                wrist_target_world: Some(self.episode.start_wrist + a),
            },
        };
        let report = self.world.step_with(&input);
        if report.divergence().is_some() {
            self.stop = Some(Stop::Diverged);
            self.last = None;
            return (-self.params.unsafe_penalty, true, false);
        }
        let t = report.t;
        let truncated = report.step >= self.max_steps;
        let (reward, stop) = match self.params.kind {
            TaskKind::HapticWall => self.haptic_reward(&report, t),
            TaskKind::Circle => (self.circle_reward(&report), None),
        };
        self.last = Some(report);
        self.stop = stop;
        (reward, stop.is_some(), truncated && stop.is_none())
    }

    fn haptic_reward(&mut self, r: &StepReport, t: f64) -> (f64, Option<Stop>) {
        let ep = &mut self.episode;
        let (pen, haptic) = r.wall.as_ref().map_or((0.0, Vector3::zeros()), |w| {
            (w.true_penetration, w.haptic_force_world)
        });
        self.penetration = pen;
        // Progress: the true tip's distance from its start, in the wall's plane.
        let d = r.truth.tip_world - ep.start_tip;
        let normal = self
            .world
            .virtual_wall()
            .map_or_else(Vector3::z, |w| w.normal_world.into_inner());
        let progress = (d - normal * d.dot(&normal)).norm();
        let mut reward = self.params.progress_per_mm * (progress - ep.progress) * 1e3
            - self.params.penetration_per_mm * pen.max(0.0) * 1e3;
        ep.progress = progress;
        if pen > -0.001 && ep.contact_since.is_none() {
            ep.contact_since = Some(t);
        }
        let vibration = ep.monitor.as_mut().and_then(|m| m.push(&haptic));
        let fully = (r.truth.incision_world - r.truth.tip_world).norm()
            >= self.world.arm().instrument_length - Gesture::default().min_outside;
        let criterion = ep.criterion;
        let stop = if pen > BREAKTHROUGH {
            Some(Stop::Breakthrough)
        } else if let (Some(v), Some(since)) = (vibration, ep.contact_since)
            && t - since >= criterion.grace
            && v > criterion.threshold
        {
            Some(Stop::Unsafe)
        } else if fully {
            Some(Stop::FullyInserted)
        } else {
            None
        };
        if matches!(stop, Some(Stop::Breakthrough | Stop::Unsafe)) {
            reward -= self.params.unsafe_penalty;
        }
        (reward, stop)
    }

    fn circle_reward(&self, r: &StepReport) -> f64 {
        let bank = self.world.estimators();
        let err = bank
            .outputs()
            .get(self.params.estimator)
            .and_then(|o| o.fulcrum_world)
            .map_or(0.1, |f| (f - r.truth.incision_world).norm().min(0.1));
        -err * 1e3
    }

    /// The truth and the episode's state, for `info`.
    pub(crate) fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let truth = self.world.truth();
        d.set_item("t", self.world.steps() as f64 * self.world.dt())?;
        d.set_item(
            "true_tip",
            PyArray1::from_slice(py, truth.tip_world.coords.as_slice()),
        )?;
        d.set_item(
            "true_fulcrum",
            PyArray1::from_slice(py, truth.incision_world.coords.as_slice()),
        )?;
        d.set_item(
            "true_wrist",
            PyArray1::from_slice(py, truth.wrist_world.coords.as_slice()),
        )?;
        if self.params.kind == TaskKind::HapticWall {
            d.set_item("penetration", self.penetration)?;
            d.set_item("progress", self.episode.progress)?;
        }
        d.set_item("stop", self.stop.map(stop_name))?;
        Ok(d)
    }
}

fn params_from(
    kind: &str,
    action_bound: f64,
    estimator: Option<&str>,
    world_labels: &[String],
) -> PyResult<TaskParams> {
    let kind = match kind {
        "haptic-wall" => TaskKind::HapticWall,
        "circle" => TaskKind::Circle,
        other => return Err(bad_argument("task", other, "haptic-wall or circle")),
    };
    let limit = match kind {
        TaskKind::HapticWall => 1e3,
        TaskKind::Circle => 1.0,
    };
    if !(action_bound > 0.0 && action_bound <= limit) {
        // Named as the Python classes name it.
        let (name, range) = match kind {
            TaskKind::HapticWall => ("max_force", "in (0, 1000] N"),
            TaskKind::Circle => ("max_offset", "in (0, 1] m"),
        };
        return Err(bad_argument(name, action_bound, range));
    }
    let estimator = match estimator {
        None => 0,
        Some(l) => world_labels.iter().position(|w| w == l).ok_or_else(|| {
            bad_argument(
                "estimator",
                l,
                &format!("one of {}", world_labels.join(", ")),
            )
        })?,
    };
    Ok(TaskParams {
        kind,
        action_bound,
        progress_per_mm: 1.0,
        penetration_per_mm: 0.1,
        unsafe_penalty: 100.0,
        estimator,
    })
}

/// The actions as rows of three (any strides), checked: shape (n, 3), finite.
/// The task's parameters and the scene's fulcrum estimate labels (from a probe world: the
/// scene, its URDF and its estimators checked before any environment is built).
fn task_of(
    py: Python<'_>,
    scene: &PyScene,
    task: &str,
    action_bound: f64,
    estimator: Option<&str>,
) -> PyResult<(TaskParams, Vec<String>)> {
    let probe =
        World::new(&scene.scene, &scene.path).map_err(|e| world_error(py, &e, &scene.path))?;
    let labels: Vec<String> = probe
        .estimators()
        .fulcrum_labels()
        .map(String::from)
        .collect();
    Ok((params_from(task, action_bound, estimator, &labels)?, labels))
}

fn action_rows(a: &PyReadonlyArray2<'_, f64>, n: usize) -> PyResult<Vec<[f64; 3]>> {
    if a.shape() != [n, 3] {
        return Err(PyValueError::new_err(format!(
            "actions must have shape ({n}, 3); got {:?}",
            a.shape()
        )));
    }
    let v = a.as_array();
    let rows: Vec<[f64; 3]> = (0..n).map(|k| [v[[k, 0]], v[[k, 1]], v[[k, 2]]]).collect();
    if let Some(x) = rows.iter().flatten().find(|x| !x.is_finite()) {
        return Err(bad_argument("action", x, "finite"));
    }
    Ok(rows)
}

/// A seed for episode `episode` of environment `index` from a base seed (splitmix64).
fn derive_seed(base: u64, index: usize, episode: u64) -> u64 {
    fulcrum_experiments::kinematic::run_seed(base, index, episode as usize)
}

/// What one world of the vector does in the next batch.
#[derive(Debug, Clone, Copy)]
enum Order {
    /// A step with this action.
    Step([f64; 3]),
    /// The next-step autoreset (or `reset()`): the world built again with this seed.
    Reset(u64),
}

type Outcome = Result<(f64, bool, bool), fulcrum_sim::world::WorldError>;

/// One world of the vector with its part of a batch: the order in, the outcome and the
/// observation out (written by whichever thread stepped it).
struct Slot {
    env: EnvCore,
    order: Order,
    /// (reward, terminated, truncated) of the last batch, or the error of its reset; `None`
    /// until the batch has run this slot.
    outcome: Option<Outcome>,
    obs: Vec<f64>,
}

/// The threads of a vector env from its `parallel` argument: `True` (or none) one per core,
/// `False` the calling thread alone, a number that many (the pool caps them at one per world).
fn threads_of(parallel: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let cores = || std::thread::available_parallelism().map_or(1, |n| n.get());
    let Some(parallel) = parallel else {
        return Ok(cores());
    };
    if parallel.is_instance_of::<PyBool>() {
        return Ok(if parallel.extract::<bool>()? {
            cores()
        } else {
            1
        });
    }
    match parallel.extract::<i64>() {
        Ok(n) if (1..=4096).contains(&n) => Ok(n as usize),
        _ => Err(bad_argument(
            "parallel",
            parallel.repr()?,
            "True (a thread per core), False (this thread alone) or a number of threads in [1, 4096]",
        )),
    }
}

fn carry_out(s: &mut Slot) {
    s.outcome = Some(match s.order {
        Order::Step(a) => Ok(s.env.step(&a)),
        Order::Reset(seed) => s.env.reset(seed).map(|()| (0.0, false, false)),
    });
    s.env.observe(&mut s.obs);
}

/// N environments of one task stepped in parallel inside Rust (Gymnasium 1.x vector semantics:
/// next-step autoreset).
#[pyclass(name = "_VectorCore", module = "fulcrum")]
pub struct PyVectorCore {
    /// The worlds, stepped by the calling thread and the pool's helpers (`spin_pool.rs`).
    pool: SpinPool<Slot>,
    needs_reset: Vec<bool>,
    episodes: Vec<u64>,
    base_seed: u64,
    labels: Vec<String>,
    path: PathBuf,
    dim: usize,
    max_steps: u64,
}

#[pymethods]
impl PyVectorCore {
    #[new]
    #[pyo3(signature = (scene, task, num_envs, action_bound, estimator = None, seed = None, parallel = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: &PyScene,
        task: &str,
        num_envs: usize,
        action_bound: f64,
        estimator: Option<&str>,
        seed: Option<u64>,
        parallel: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        if !(1..=4096).contains(&num_envs) {
            return Err(bad_argument("num_envs", num_envs, "in [1, 4096]"));
        }
        let base_seed = seed.unwrap_or(scene.scene.seed);
        let (params, labels) = task_of(py, scene, task, action_bound, estimator)?;
        let (sc, path) = (&scene.scene, &scene.path);
        let envs = py
            .detach(|| {
                (0..num_envs)
                    .into_par_iter()
                    .map(|i| EnvCore::new(sc, path, params, derive_seed(base_seed, i, 0)))
                    .collect::<Result<Vec<_>, _>>()
            })
            .map_err(|e| world_error(py, &e, &scene.path))?;
        let (dim, max_steps) = (envs[0].dim, envs[0].max_steps);
        let slots = envs
            .into_iter()
            .map(|env| {
                let mut obs = vec![0.0; dim];
                env.observe(&mut obs);
                Slot {
                    env,
                    order: Order::Step([0.0; 3]),
                    outcome: None,
                    obs,
                }
            })
            .collect();
        let threads = threads_of(parallel)?;
        Ok(Self {
            pool: SpinPool::new(slots, carry_out, threads)
                .map_err(|e| crate::errors::runtime(&e))?,
            needs_reset: vec![false; num_envs],
            episodes: vec![0; num_envs],
            base_seed,
            labels,
            path: scene.path.clone(),
            dim,
            max_steps,
        })
    }

    /// Observation length.
    #[getter]
    fn dim(&self) -> usize {
        self.dim
    }

    /// Labels of the fulcrum estimates in the observation.
    #[getter]
    fn estimator_labels(&self) -> Vec<String> {
        self.labels.clone()
    }

    /// Steps of an episode before truncation.
    #[getter]
    fn max_steps(&self) -> u64 {
        self.max_steps
    }

    /// The threads that step the worlds, the calling thread included.
    #[getter]
    fn threads(&self) -> usize {
        self.pool.threads()
    }

    /// Resets every environment (seeds derived from `seed`, or the next episode's); returns
    /// the observations (num_envs, dim).
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if let Some(s) = seed {
            self.base_seed = s;
            self.episodes.iter_mut().for_each(|e| *e = 0);
        } else {
            self.episodes.iter_mut().for_each(|e| *e += 1);
        }
        for (i, &episode) in self.episodes.iter().enumerate() {
            self.order(i, Order::Reset(derive_seed(self.base_seed, i, episode)));
        }
        self.run(py)?;
        self.settle(py)?;
        self.observations(py)
    }

    /// Steps every environment with its row of `actions` (num_envs, 3), in parallel; an
    /// environment whose episode ended on the previous step is reset instead (reward 0, not
    /// terminated). Returns (observations, rewards, terminated, truncated).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let n = self.pool.len();
        let a = action_rows(&actions, n)?;
        for (i, action) in a.into_iter().enumerate() {
            let order = if self.needs_reset[i] {
                self.episodes[i] += 1;
                Order::Reset(derive_seed(self.base_seed, i, self.episodes[i]))
            } else {
                Order::Step(action)
            };
            self.order(i, order);
        }
        self.run(py)?;
        let (rewards, terminated, truncated) = self.settle(py)?;
        Ok((
            self.observations(py)?,
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
        ))
    }

    /// The info of environment `index` (the truth, the episode's state).
    fn info<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        if index >= self.pool.len() {
            return Err(bad_argument("index", index, "below num_envs"));
        }
        self.pool.item(index).env.info(py)
    }
}

impl PyVectorCore {
    fn order(&self, i: usize, order: Order) {
        let mut slot = self.pool.item(i);
        slot.order = order;
        slot.outcome = None;
    }

    /// The batch, with the GIL released; a panic in a world's step (a broken invariant) comes
    /// back as a `RuntimeError`, after the other worlds' outcomes are settled.
    fn run(&mut self, py: Python<'_>) -> PyResult<()> {
        let pool = &self.pool;
        let r = py.detach(|| pool.run());
        if let Err(message) = r {
            let _ = self.settle(py);
            return Err(pyo3::exceptions::PyRuntimeError::new_err(format!(
                "a world's step failed on a broken invariant (a bug in fulcrum): {message}"
            )));
        }
        Ok(())
    }

    /// Takes every world's outcome of the last batch and records which episodes ended, so the
    /// next step resets them; a world whose reset failed, or that a panic left unstepped, is
    /// built again on the next step. Returns (rewards, terminated, truncated), or the first
    /// world's error once all are recorded (the Python exception of a failed reset).
    #[allow(clippy::type_complexity)]
    fn settle(&mut self, py: Python<'_>) -> PyResult<(Vec<f64>, Vec<bool>, Vec<bool>)> {
        let n = self.pool.len();
        let (mut rewards, mut terminated, mut truncated) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let mut first_error = None;
        for i in 0..n {
            let outcome = self.pool.item(i).outcome.take();
            let (rw, te, tr) = match outcome {
                Some(Ok(o)) => {
                    self.needs_reset[i] = o.1 || o.2;
                    o
                }
                Some(Err(e)) => {
                    first_error.get_or_insert_with(|| world_error(py, &e, &self.path));
                    self.needs_reset[i] = true;
                    (0.0, false, false)
                }
                None => {
                    first_error.get_or_insert_with(|| {
                        pyo3::exceptions::PyRuntimeError::new_err(
                            "a world of the vector was not stepped (a bug in fulcrum)",
                        )
                    });
                    self.needs_reset[i] = true;
                    (0.0, false, false)
                }
            };
            rewards.push(rw);
            terminated.push(te);
            truncated.push(tr);
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok((rewards, terminated, truncated)),
        }
    }

    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, dim) = (self.pool.len(), self.dim);
        let mut flat = Vec::with_capacity(n * dim);
        for i in 0..n {
            flat.extend_from_slice(&self.pool.item(i).obs);
        }
        numpy::ndarray::Array2::from_shape_vec((n, dim), flat)
            .map(|a| numpy::IntoPyArray::into_pyarray(a, py))
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

/// One environment: the engine side of `fulcrum.envs.HapticWall` and `FulcrumCircle`.
#[pyclass(name = "_EnvCore", module = "fulcrum")]
pub struct PyEnvCore {
    // A Mutex only to make the class Sync: `&mut self` methods reach it with `get_mut`.
    env: Mutex<EnvCore>,
    labels: Vec<String>,
}

#[pymethods]
impl PyEnvCore {
    #[new]
    #[pyo3(signature = (scene, task, action_bound, estimator = None, seed = None))]
    fn new(
        py: Python<'_>,
        scene: &PyScene,
        task: &str,
        action_bound: f64,
        estimator: Option<&str>,
        seed: Option<u64>,
    ) -> PyResult<Self> {
        let seed = seed.unwrap_or(scene.scene.seed);
        let (params, labels) = task_of(py, scene, task, action_bound, estimator)?;
        let env = EnvCore::new(&scene.scene, &scene.path, params, seed)
            .map_err(|e| world_error(py, &e, &scene.path))?;
        Ok(Self {
            env: Mutex::new(env),
            labels,
        })
    }

    /// Observation length.
    #[getter]
    fn dim(&mut self) -> usize {
        self.env_mut().dim
    }

    /// Labels of the fulcrum estimates in the observation.
    #[getter]
    fn estimator_labels(&self) -> Vec<String> {
        self.labels.clone()
    }

    /// Steps of an episode before truncation.
    #[getter]
    fn max_steps(&mut self) -> u64 {
        self.env_mut().max_steps
    }

    /// Builds the world again with `seed`; returns the first observation.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let env = self.env_mut();
        let r = py.detach(|| env.reset(seed));
        if let Err(e) = r {
            let path = self.env_mut().path.clone();
            return Err(world_error(py, &e, &path));
        }
        Ok(self.observation(py))
    }

    /// One step: (observation, reward, terminated, truncated).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: numpy::PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool)> {
        let v = action.as_array();
        if v.len() != 3 {
            return Err(PyValueError::new_err(format!(
                "action must have 3 components, got {}",
                v.len()
            )));
        }
        let a = [v[0], v[1], v[2]];
        if let Some(v) = a.iter().find(|v| !v.is_finite()) {
            return Err(bad_argument("action", v, "finite"));
        }
        let env = self.env_mut();
        let (reward, terminated, truncated) = py.detach(|| env.step(&a));
        Ok((self.observation(py), reward, terminated, truncated))
    }

    /// The truth and the episode's state.
    fn info<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.env_mut().info(py)
    }
}

impl PyEnvCore {
    fn env_mut(&mut self) -> &mut EnvCore {
        self.env.get_mut().unwrap_or_else(|p| p.into_inner())
    }

    fn observation<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let env = self.env_mut();
        let mut v = vec![0.0; env.dim];
        env.observe(&mut v);
        PyArray1::from_vec(py, v)
    }
}
