//! The vector environment's engine side: N [`TaskEnv`]s stepped in parallel inside Rust on a
//! [`SpinPool`], each world's episodes seeded from the base seed. The Python classes
//! `fulcrum.envs.HapticWallVector` and `FulcrumCircleVector` wrap it; what it shares with one
//! environment is in [`crate::env_core`].

use crate::env_core::{
    INFO_LEN, INFO_SCALARS, INFO_VECTORS, action3, describe, info_row, task_error,
};
use crate::errors::{bad_argument, runtime};
use crate::scene::PyScene;
use crate::task_args::config;
use fulcrum_experiments::spin_pool::SpinPool;
use fulcrum_experiments::task::{Ending, StepOutcome, TaskEnv, TaskError, Terms};
use numpy::{PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Mutex;

/// A seed for episode `episode` of environment `index` from a base seed (splitmix64).
fn derive_seed(base: u64, index: usize, episode: u64) -> u64 {
    fulcrum_experiments::stats::run_seed(base, index, episode as usize)
}

/// What one world of the vector does in the next batch.
#[derive(Debug, Clone, Copy)]
enum Order {
    /// A step with this action.
    Step([f64; 3]),
    /// The next-step autoreset (or `reset()`): the world built again with this seed.
    Reset(u64),
}

type Outcome = Result<StepOutcome, TaskError>;

/// One world of the vector with its part of a batch: the order in, the outcome, the
/// observation and the info row out (written by whichever thread stepped it).
struct Slot {
    env: TaskEnv,
    order: Order,
    /// The outcome of the last batch; `None` until the batch has run this slot.
    outcome: Option<Outcome>,
    obs: Vec<f32>,
    info: [f64; INFO_LEN],
}

impl Slot {
    /// A world's slot with its first observation and info.
    fn new(env: TaskEnv) -> Self {
        let mut obs = vec![0.0; env.dim()];
        env.observe(&mut obs);
        let mut info = [0.0; INFO_LEN];
        info_row(&env.info(), &mut info);
        Self {
            env,
            order: Order::Step([0.0; 3]),
            outcome: None,
            obs,
            info,
        }
    }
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
        Order::Step(a) => s.env.step(&a),
        Order::Reset(seed) => s.env.reset(seed).map(|()| StepOutcome {
            terms: Terms::default(),
            terminated: false,
            truncated: false,
            ending: None,
        }),
    });
    s.env.observe(&mut s.obs);
    info_row(&s.env.info(), &mut s.info);
}

/// N environments of one task stepped in parallel inside Rust (Gymnasium 1.x vector semantics:
/// next-step autoreset).
#[pyclass(name = "_VectorCore", module = "fulcrum")]
pub struct PyVectorCore {
    /// Everything a step changes, behind a lock that a second thread finds taken (and is
    /// told so) instead of PyO3's "Already borrowed".
    state: Mutex<VectorState>,
    path: PathBuf,
    dim: usize,
}

struct VectorState {
    /// The worlds, stepped by the calling thread and the pool's helpers (`spin_pool.rs`).
    pool: SpinPool<Slot>,
    needs_reset: Vec<bool>,
    episodes: Vec<u64>,
    base_seed: u64,
}

#[pymethods]
impl PyVectorCore {
    #[new]
    #[pyo3(signature = (scene, task, num_envs, seed = None, parallel = None, control_hz = None,
        max_episode_steps = None, action = None, max_speed = None, max_force = None,
        max_offset = None, estimator = None, warm_start = None, scripted = None, rewards = None,
        randomize = None, observation = None, response_time = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: &PyScene,
        task: &str,
        num_envs: usize,
        seed: Option<u64>,
        parallel: Option<&Bound<'_, PyAny>>,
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
        randomize: Option<&Bound<'_, PyAny>>,
        observation: Option<&str>,
        response_time: Option<f64>,
    ) -> PyResult<Self> {
        if !(1..=4096).contains(&num_envs) {
            return Err(bad_argument("num_envs", num_envs, "in [1, 4096]"));
        }
        let threads = threads_of(parallel)?;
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
            None,
            randomize,
            observation,
            response_time,
        )?;
        let base_seed = seed.unwrap_or(scene.scene.seed);
        let (sc, path) = (&scene.scene, &scene.path);
        // The first world checks the scene and the arguments before the others are built.
        let first = py
            .detach(|| TaskEnv::new(sc, cfg.clone(), derive_seed(base_seed, 0, 0)))
            .map_err(|e| task_error(py, &e, path))?;
        let rest = py
            .detach(|| {
                (1..num_envs)
                    .into_par_iter()
                    .map(|i| TaskEnv::new(sc, cfg.clone(), derive_seed(base_seed, i, 0)))
                    .collect::<Result<Vec<_>, _>>()
            })
            .map_err(|e| task_error(py, &e, path))?;
        let dim = first.dim();
        let slots = std::iter::once(first).chain(rest).map(Slot::new).collect();
        Ok(Self {
            state: Mutex::new(VectorState {
                pool: SpinPool::new(slots, carry_out, threads).map_err(|e| runtime(&e))?,
                needs_reset: vec![false; num_envs],
                episodes: vec![0; num_envs],
                base_seed,
            }),
            path: scene.path.clone(),
            dim,
        })
    }

    /// dim, bounds, mask, labels, max_steps, physics_steps_per_action (of the first world).
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let state = self.lock()?;
        describe(py, &state.pool.item(0).env)
    }

    /// The threads that step the worlds, the calling thread included.
    #[getter]
    fn threads(&self) -> PyResult<usize> {
        Ok(self.lock()?.pool.threads())
    }

    /// The names of the info numbers: (scalars, 3-vectors), in the order of `step`'s info array.
    #[staticmethod]
    fn info_names() -> (Vec<&'static str>, Vec<&'static str>) {
        (INFO_SCALARS.to_vec(), INFO_VECTORS.to_vec())
    }

    /// Resets every environment (seeds derived from `seed`, or the next episode's); returns
    /// (observations (num_envs, dim), info numbers (num_envs, k), endings).
    #[pyo3(signature = (seed = None))]
    #[allow(clippy::type_complexity)]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<f64>>,
        Vec<Option<&'static str>>,
    )> {
        let mut state = self.lock()?;
        let st = &mut *state;
        if let Some(s) = seed {
            st.base_seed = s;
            st.episodes.iter_mut().for_each(|e| *e = 0);
        } else {
            st.episodes.iter_mut().for_each(|e| *e += 1);
        }
        let orders: Vec<Order> = (0..st.episodes.len())
            .map(|i| Order::Reset(derive_seed(st.base_seed, i, st.episodes[i])))
            .collect();
        let (_, _, _, endings) = self.batch(py, st, orders)?;
        let (obs, info) = self.arrays(py, st)?;
        Ok((obs, info, endings))
    }

    /// Steps every environment with its row of `actions` (num_envs, 3), in parallel; an
    /// environment whose episode ended on the previous step is reset instead (reward 0, not
    /// terminated). Returns (observations, rewards, terminated, truncated, info numbers,
    /// endings).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray2<f64>>,
        Vec<Option<&'static str>>,
    )> {
        let mut state = self.lock()?;
        let st = &mut *state;
        let n = st.needs_reset.len();
        if actions.shape() != [n, 3] {
            return Err(PyValueError::new_err(format!(
                "actions must have shape ({n}, 3); got {:?}",
                actions.shape()
            )));
        }
        let v = actions.as_array();
        // Every action checked before any world's episode count moves on.
        let rows = (0..n)
            .map(|i| action3(&[v[[i, 0]], v[[i, 1]], v[[i, 2]]]))
            .collect::<PyResult<Vec<_>>>()?;
        let mut orders = Vec::with_capacity(n);
        for (i, a) in rows.into_iter().enumerate() {
            orders.push(if st.needs_reset[i] {
                st.episodes[i] += 1;
                Order::Reset(derive_seed(st.base_seed, i, st.episodes[i]))
            } else {
                Order::Step(a)
            });
        }
        let (rewards, terminated, truncated, endings) = self.batch(py, st, orders)?;
        let (obs, info) = self.arrays(py, st)?;
        Ok((
            obs,
            PyArray1::from_vec(py, rewards),
            PyArray1::from_vec(py, terminated),
            PyArray1::from_vec(py, truncated),
            info,
            endings,
        ))
    }
}

type Batch = (Vec<f64>, Vec<bool>, Vec<bool>, Vec<Option<&'static str>>);

impl PyVectorCore {
    /// The pool, or an error naming the misuse when another thread is stepping it.
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, VectorState>> {
        match self.state.try_lock() {
            Ok(g) => Ok(g),
            Err(std::sync::TryLockError::Poisoned(p)) => Ok(p.into_inner()),
            Err(std::sync::TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(
                "this vector env is being stepped or reset by another thread: a vector env is \
                 used from one thread at a time",
            )),
        }
    }

    /// Runs one batch of `orders` with the GIL released, then takes every world's outcome and
    /// records which episodes ended, so the next step resets them; a world whose reset failed,
    /// or that a panic left unstepped, is built again on the next step. Returns the first
    /// world's error once all are recorded; a panic in a world's step (a broken invariant) is
    /// a `RuntimeError`.
    fn batch(&self, py: Python<'_>, st: &mut VectorState, orders: Vec<Order>) -> PyResult<Batch> {
        let pool = &st.pool;
        for (i, order) in orders.into_iter().enumerate() {
            let mut slot = pool.item(i);
            slot.order = order;
            slot.outcome = None;
        }
        let ran = py.detach(|| pool.run());
        let n = pool.len();
        let mut b: Batch = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let mut first_error = None;
        for i in 0..n {
            let outcome = pool.item(i).outcome.take();
            let (rw, te, tr, end) = match outcome {
                Some(Ok(o)) => {
                    st.needs_reset[i] = o.terminated || o.truncated;
                    (
                        o.terms.total(),
                        o.terminated,
                        o.truncated,
                        o.ending.map(Ending::name),
                    )
                }
                Some(Err(e)) => {
                    first_error.get_or_insert_with(|| task_error(py, &e, &self.path));
                    st.needs_reset[i] = true;
                    (0.0, false, false, None)
                }
                None => {
                    first_error.get_or_insert_with(|| {
                        PyRuntimeError::new_err(
                            "a world of the vector was not stepped (a bug in fulcrum)",
                        )
                    });
                    st.needs_reset[i] = true;
                    (0.0, false, false, None)
                }
            };
            b.0.push(rw);
            b.1.push(te);
            b.2.push(tr);
            b.3.push(end);
        }
        if let Err(message) = ran {
            return Err(PyRuntimeError::new_err(format!(
                "a world's step failed on a broken invariant (a bug in fulcrum): {message}"
            )));
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(b),
        }
    }

    #[allow(clippy::type_complexity)]
    fn arrays<'py>(
        &self,
        py: Python<'py>,
        st: &VectorState,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f64>>)> {
        let pool = &st.pool;
        let (n, dim) = (pool.len(), self.dim);
        let mut obs = Vec::with_capacity(n * dim);
        let mut info = Vec::with_capacity(n * INFO_LEN);
        for i in 0..n {
            let s = pool.item(i);
            obs.extend_from_slice(&s.obs);
            info.extend_from_slice(&s.info);
        }
        Ok((matrix(py, obs, n, dim)?, matrix(py, info, n, INFO_LEN)?))
    }
}

/// `v` (rows of `k`) as an (n, k) numpy array.
fn matrix<T: numpy::Element>(
    py: Python<'_>,
    v: Vec<T>,
    n: usize,
    k: usize,
) -> PyResult<Bound<'_, PyArray2<T>>> {
    numpy::ndarray::Array2::from_shape_vec((n, k), v)
        .map(|a| numpy::IntoPyArray::into_pyarray(a, py))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}
