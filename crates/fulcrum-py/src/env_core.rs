//! One Gymnasium environment's engine side: a [`TaskEnv`] (the task's observation, reward terms
//! and endings are computed in Rust, `control_hz` env steps per second, the physics at the
//! scene's rate inside), and what the vector environment shares with it: the errors, `info`'s
//! rows and dicts, the description of the spaces, the action and the observation. The Python
//! classes `fulcrum.envs.HapticWall` and `FulcrumCircle` wrap it.

use crate::errors::{bad_argument, runtime, world_error};
use crate::scene::PyScene;
use crate::task_args::config;
use fulcrum_experiments::task::{Ending, StepOutcome, TaskEnv, TaskError, TaskInfo, Terms};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// A task error as the Python exception of its kind (the CLI's text).
pub(crate) fn task_error(py: Python<'_>, e: &TaskError, scene: &Path) -> PyErr {
    match e {
        TaskError::Argument { .. } | TaskError::Ranges(_) | TaskError::WarmStart { .. } => {
            PyValueError::new_err(e.to_string())
        }
        TaskError::World(w) => world_error(py, w, scene),
        TaskError::Folder { .. } => pyo3::exceptions::PyOSError::new_err(e.to_string()),
        _ => runtime(e),
    }
}

/// The numbers of `info`, in [`INFO_SCALARS`] then [`INFO_VECTORS`] order (3 each).
pub(crate) const INFO_SCALARS: [&str; 15] = [
    "is_success",
    "t",
    "env_steps",
    "insertion_depth",
    "penetration",
    "slid",
    "contact_share",
    "vibration",
    "error",
    "body_wall_force",
    Terms::NAMES[0],
    Terms::NAMES[1],
    Terms::NAMES[2],
    Terms::NAMES[3],
    Terms::NAMES[4],
];
pub(crate) const INFO_VECTORS: [&str; 4] = ["true_tip", "true_fulcrum", "true_wrist", "hand_force"];
pub(crate) const INFO_LEN: usize = INFO_SCALARS.len() + 3 * INFO_VECTORS.len();

pub(crate) fn info_row(i: &TaskInfo, out: &mut [f64]) {
    let t = i.terms.values();
    let scalars = [
        f64::from(u8::from(i.is_success)),
        i.t,
        i.env_steps as f64,
        i.insertion_depth,
        i.penetration,
        i.slid,
        i.contact_share,
        i.vibration,
        i.error,
        i.body_wall_force,
        t[0],
        t[1],
        t[2],
        t[3],
        t[4],
    ];
    out[..scalars.len()].copy_from_slice(&scalars);
    let mut k = scalars.len();
    for v in [i.true_tip, i.true_fulcrum, i.true_wrist, i.hand_force] {
        out[k..k + 3].copy_from_slice(&v);
        k += 3;
    }
}

/// `info` of one environment as a dict: the truth, the reward terms, `ending`, and at an
/// episode's end `is_success`.
///
/// `template` keeps the first dict of this env: each later one starts as its copy, its table
/// already sized for every key (building the dict key by key resized it three times a step).
pub(crate) fn info_dict<'py>(
    py: Python<'py>,
    env: &TaskEnv,
    template: &mut Option<Py<PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    // The keys as Python strings, made once (a step at 1 kHz would otherwise make 23).
    static KEYS: pyo3::sync::PyOnceLock<Vec<Py<pyo3::types::PyString>>> =
        pyo3::sync::PyOnceLock::new();
    let keys = KEYS.get_or_init(py, || {
        INFO_SCALARS
            .iter()
            .chain(INFO_VECTORS.iter())
            .chain(["ending"].iter())
            .map(|k| pyo3::types::PyString::intern(py, k).unbind())
            .collect()
    });
    let info = env.info();
    let mut row = [0.0; INFO_LEN];
    info_row(&info, &mut row);
    let d = match template {
        Some(t) => t.bind(py).copy()?,
        None => PyDict::new(py),
    };
    for (k, key) in keys.iter().enumerate().take(INFO_SCALARS.len()).skip(1) {
        // Keys of the other task are left out (their values are NaN).
        if row[k].is_nan() {
            if d.contains(key.bind(py))? {
                d.del_item(key.bind(py))?;
            }
            continue;
        }
        d.set_item(key.bind(py), row[k])?;
    }
    for k in 0..INFO_VECTORS.len() {
        let at = INFO_SCALARS.len() + 3 * k;
        d.set_item(
            keys[INFO_SCALARS.len() + k].bind(py),
            PyArray1::from_slice(py, &row[at..at + 3]),
        )?;
    }
    d.set_item(keys[keys.len() - 1].bind(py), info.ending.map(Ending::name))?;
    // On every step (False until the goal is reached): an episode that Gymnasium's TimeLimit
    // truncates still tells Stable-Baselines3's Monitor it did not succeed.
    d.set_item(keys[0].bind(py), info.is_success)?;
    if template.is_none() {
        *template = Some(d.copy()?.unbind());
    }
    Ok(d)
}

/// The properties both cores expose, from one environment.
pub(crate) fn describe<'py>(py: Python<'py>, env: &TaskEnv) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("dim", env.dim())?;
    d.set_item("bounds", PyArray1::from_slice(py, env.bounds()))?;
    d.set_item("scales", PyArray1::from_slice(py, env.scales()))?;
    let m = env.mask_range();
    d.set_item("mask", (m.start, m.end))?;
    d.set_item("labels", env.labels().to_vec())?;
    d.set_item("max_steps", env.max_steps())?;
    d.set_item("physics_steps_per_action", env.physics_steps_per_action())?;
    d.set_item("control_hz", env.config().control_hz)?;
    Ok(d)
}

pub(crate) fn action3(v: &[f64]) -> PyResult<[f64; 3]> {
    if v.len() != 3 {
        return Err(PyValueError::new_err(format!(
            "action must have 3 components, got {}",
            v.len()
        )));
    }
    let a = [v[0], v[1], v[2]];
    if let Some(x) = a.iter().find(|x| !x.is_finite()) {
        return Err(bad_argument(
            "action",
            x,
            "finite (each component in [-1, 1])",
        ));
    }
    Ok(a)
}

/// One environment: the engine side of `fulcrum.envs.HapticWall` and `FulcrumCircle`.
#[pyclass(name = "_EnvCore", module = "fulcrum")]
pub struct PyEnvCore {
    // Locked with `try_lock`: two threads stepping one env get an error that says so (PyO3's
    // borrow of a `&mut self` method said only "Already borrowed").
    state: Mutex<EnvState>,
    path: PathBuf,
}

/// The env and the first `info` dict it made (each later one starts as its copy).
struct EnvState {
    env: TaskEnv,
    info_template: Option<Py<PyDict>>,
}

#[pymethods]
impl PyEnvCore {
    #[new]
    #[pyo3(signature = (scene, task, seed = None, control_hz = None, max_episode_steps = None,
        action = None, max_speed = None, max_force = None, max_offset = None, estimator = None,
        warm_start = None, scripted = None, rewards = None, record = None, randomize = None,
        observation = None, response_time = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: &PyScene,
        task: &str,
        seed: Option<u64>,
        control_hz: Option<f64>,
        max_episode_steps: Option<u64>,
        action: Option<&str>,
        max_speed: Option<f64>,
        max_force: Option<f64>,
        max_offset: Option<f64>,
        estimator: Option<String>,
        warm_start: Option<bool>,
        scripted: Option<bool>,
        rewards: Option<&Bound<'_, PyDict>>,
        record: Option<PathBuf>,
        randomize: Option<&Bound<'_, PyAny>>,
        observation: Option<&str>,
        response_time: Option<f64>,
    ) -> PyResult<Self> {
        let cfg = config(
            task,
            control_hz,
            max_episode_steps,
            action,
            max_speed,
            max_force,
            max_offset,
            estimator,
            warm_start,
            scripted,
            rewards,
            record,
            randomize,
            observation,
            response_time,
        )?;
        let seed = seed.unwrap_or(scene.scene.seed);
        let (sc, path) = (&scene.scene, &scene.path);
        let env = py
            .detach(|| TaskEnv::new(sc, cfg, seed))
            .map_err(|e| task_error(py, &e, path))?;
        Ok(Self {
            state: Mutex::new(EnvState {
                env,
                info_template: None,
            }),
            path: scene.path.clone(),
        })
    }

    /// dim, bounds, mask (start, end), labels, max_steps, physics_steps_per_action.
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        describe(py, &self.lock()?.env)
    }

    /// What this episode drew (a randomized task: SI values by name), or None.
    fn setting<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let guard = self.lock()?;
        let Some(s) = guard.env.setting() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        for (name, v) in fulcrum_experiments::task::Setting::NAMES
            .iter()
            .zip(s.values())
        {
            d.set_item(name, v)?;
        }
        Ok(Some(d))
    }

    /// Builds the world again with `seed`; returns (observation, info).
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let mut guard = self.lock()?;
        let st = &mut *guard;
        let env = &mut st.env;
        py.detach(|| env.reset(seed))
            .map_err(|e| task_error(py, &e, &self.path))?;
        let info = info_dict(py, &st.env, &mut st.info_template)?;
        Ok((observation(py, &st.env), info))
    }

    /// One env step: (observation, reward, terminated, truncated, info). `action`: three
    /// numbers (a float32 or float64 array, or a sequence), converted here, not in Python.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = if let Ok(v) = action.cast::<PyArray1<f32>>() {
            let v = v.readonly();
            let v = v.as_array();
            let mut a = [0.0; 3];
            if v.len() == 3 {
                a.iter_mut()
                    .zip(v.iter())
                    .for_each(|(a, &x)| *a = f64::from(x));
                action3(&a)?
            } else {
                action3(&v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>())?
            }
        } else if let Ok(v) = action.cast::<PyArray1<f64>>() {
            let v = v.readonly();
            let v = v.as_array();
            match v.as_slice() {
                Some(s) => action3(s)?,
                None => action3(&v.to_vec())?,
            }
        } else {
            let v: Vec<f64> = action.extract().map_err(|_| {
                pyo3::exceptions::PyTypeError::new_err(format!(
                    "action must be 3 numbers (an array or a sequence), not {}",
                    action
                        .get_type()
                        .name()
                        .map_or_else(|_| "?".into(), |n| n.to_string())
                ))
            })?;
            action3(&v)?
        };
        let mut guard = self.lock()?;
        let st = &mut *guard;
        let env = &mut st.env;
        let o: StepOutcome = py
            .detach(|| env.step(&a))
            .map_err(|e| task_error(py, &e, &self.path))?;
        let info = info_dict(py, &st.env, &mut st.info_template)?;
        Ok((
            observation(py, &st.env),
            o.terms.total(),
            o.terminated,
            o.truncated,
            info,
        ))
    }

    /// Sets the env steps of an episode (Gymnasium's `make(…, max_episode_steps=n)`).
    fn set_max_steps(&self, py: Python<'_>, n: u64) -> PyResult<()> {
        self.lock()?
            .env
            .set_max_steps(n)
            .map_err(|e| task_error(py, &e, &self.path))
    }

    /// Closes the episode's recording, if any.
    fn close(&self) -> PyResult<()> {
        self.lock()?.env.finish_recording().map_err(|e| runtime(&e))
    }
}

impl PyEnvCore {
    /// The env, or an error naming the misuse when another thread is stepping it.
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, EnvState>> {
        match self.state.try_lock() {
            Ok(g) => Ok(g),
            Err(std::sync::TryLockError::Poisoned(p)) => Ok(p.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(
                "this env is being stepped or reset by another thread: an env is used from one \
                 thread at a time (a vector env steps many worlds in parallel)",
            )),
        }
    }
}

pub(crate) fn observation<'py>(py: Python<'py>, env: &TaskEnv) -> Bound<'py, PyArray1<f32>> {
    let mut v = vec![0.0f32; env.dim()];
    env.observe(&mut v);
    PyArray1::from_vec(py, v)
}
