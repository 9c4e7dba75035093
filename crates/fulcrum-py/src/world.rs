//! `fulcrum.World`: one simulated world, stepped from Python or run through the one driver.

use crate::errors::{bad_argument, diverged, runtime, world_error};
use crate::models::{ErrorSlot, PyBodyWall, PyHand, extract_vec3};
use crate::scene::PyScene;
use crate::step_report::{Labels, PyStepReport};
use fulcrum_experiments::ExperimentError;
use fulcrum_experiments::observers::StepColumns;
use fulcrum_experiments::writers::Column;
use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::run::{Flow, Observer, RunOutcome, Runner, StopCause};
use fulcrum_sim::scene::CompiledScene;
use fulcrum_sim::world::{StepInput, StepReport, World};
use nalgebra::Point3;
use numpy::PyArray1;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The most |force| accepted from Python for one step, N (a hand pushes tens of newtons).
pub(crate) const MAX_INPUT_FORCE: f64 = 1e4;
/// The most |coordinate| of a wrist target accepted from Python, m.
pub(crate) const MAX_INPUT_POSITION: f64 = 1e3;

/// A world and what it was built from (to build it again on `reset`).
pub(crate) struct WorldState {
    pub world: World,
    pub scene: CompiledScene,
    pub path: PathBuf,
    pub seed: u64,
    body_wall: Option<Py<PyAny>>,
    hand: Option<Py<PyAny>>,
    pub errors: ErrorSlot,
    /// Labels of the fulcrum outputs and of the tips, in the bank's order.
    pub fulcrum_labels: Arc<[String]>,
    pub tip_labels: Arc<[String]>,
    /// Names of the `[[fixtures]]`, in file order.
    pub fixture_names: Arc<[String]>,
    /// Why the last `run()` ended before its duration (`None`: it ran it, or none ran yet).
    pub stop: Option<String>,
}

impl WorldState {
    pub(crate) fn build(
        py: Python<'_>,
        scene: &CompiledScene,
        seed: u64,
        body_wall: Option<Py<PyAny>>,
        hand: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        let scene = scene.clone().with_seed(seed);
        let path = scene.path();
        let errors = ErrorSlot::default();
        let mut builder = World::builder(&scene);
        if let Some(b) = &body_wall {
            builder = builder.body_wall(Box::new(PyBodyWall::new(b.clone_ref(py), errors.clone())));
        }
        if let Some(h) = &hand {
            builder = builder.hand(Box::new(PyHand::new(h.clone_ref(py), errors.clone())));
        }
        let world = builder.build().map_err(|e| world_error(py, &e, path))?;
        if let Some(e) = errors.take(py, 0, 0.0) {
            return Err(e);
        }
        let bank = world.estimators();
        let fulcrum_labels = bank.fulcrum_labels().map(String::from).collect();
        let tip_labels = bank.tip_labels().map(String::from).collect();
        let fixture_names = world
            .fixtures()
            .iter()
            .map(|f| f.name().to_owned())
            .collect();
        Ok(Self {
            world,
            path: path.to_owned(),
            scene,
            seed,
            body_wall,
            hand,
            errors,
            fulcrum_labels,
            tip_labels,
            fixture_names,
            stop: None,
        })
    }

    fn rebuild(&mut self, py: Python<'_>, seed: u64) -> PyResult<()> {
        let body_wall = self.body_wall.as_ref().map(|b| b.clone_ref(py));
        let hand = self.hand.as_ref().map(|h| h.clone_ref(py));
        if let Some(b) = &body_wall {
            let obj = b.bind(py);
            if obj.hasattr("reset")? {
                obj.call_method0("reset")?;
            }
        }
        *self = Self::build(py, &self.scene, seed, body_wall, hand)?;
        Ok(())
    }

    /// One step with `input`; a divergence or a Python model's exception is raised.
    pub(crate) fn step(&mut self, py: Python<'_>, input: &StepInput) -> PyResult<StepReport> {
        let world = &mut self.world;
        let report = py.detach(|| world.step_with(input));
        if let Some(e) = self.errors.take(py, report.step, report.t) {
            return Err(e);
        }
        if let Some(quantity) = report.divergence() {
            return Err(diverged(
                py,
                &self.scene.name_or(&self.path),
                report.step,
                report.t,
                quantity,
            ));
        }
        Ok(report)
    }
}

/// Checks a per-step input from Python.
pub(crate) fn step_input(
    hand_force: Option<&Bound<'_, PyAny>>,
    wrist_target: Option<&Bound<'_, PyAny>>,
) -> PyResult<StepInput> {
    let hand_force_world = hand_force
        .map(|f| extract_vec3(f, "hand_force"))
        .transpose()?;
    if let Some(f) = hand_force_world
        && !(f.norm() <= MAX_INPUT_FORCE)
    {
        return Err(bad_argument("|hand_force|", f.norm(), "at most 1e4 N"));
    }
    let wrist_target_world = wrist_target
        .map(|p| extract_vec3(p, "wrist_target").map(Point3::from))
        .transpose()?;
    if let Some(p) = wrist_target_world
        && !(p.coords.amax() <= MAX_INPUT_POSITION)
    {
        return Err(bad_argument(
            "wrist_target",
            format!("{p:?}"),
            "within ±1000 m",
        ));
    }
    Ok(StepInput {
        hand_force_world,
        wrist_target_world,
    })
}

/// Watches a run from Python: stops it when a Python model raised, and checks for signals
/// (Ctrl-C) every 20 ms of wall time.
struct PythonGuard {
    errors: ErrorSlot,
    interrupted: Arc<AtomicBool>,
    signal: Option<PyErr>,
    last_check: Instant,
}

impl Observer<ExperimentError> for PythonGuard {
    fn step(&mut self, _r: &StepReport, _w: &World) -> Result<Flow, ExperimentError> {
        if self.errors.is_set() {
            return Ok(Flow::Stop);
        }
        if self.last_check.elapsed() >= Duration::from_millis(20) {
            self.last_check = Instant::now();
            if let Err(e) = Python::attach(|py| py.check_signals()) {
                self.signal = Some(e);
                self.interrupted.store(true, Ordering::SeqCst);
                return Ok(Flow::Stop);
            }
        }
        Ok(Flow::Continue)
    }
}

/// A simulated world of a scene: the arm in rapier with its body wall and trocar, the sensors,
/// the controller, the virtual wall and the hand, and the estimators in the loop.
#[pyclass(name = "World", module = "fulcrum")]
pub struct PyWorld {
    state: Mutex<WorldState>,
}

impl PyWorld {
    fn lock(&self) -> PyResult<MutexGuard<'_, WorldState>> {
        self.state.try_lock().map_err(|_| {
            PyRuntimeError::new_err(
                "this World is busy: a body-wall model or a hand cannot call back into the world that is stepping it",
            )
        })
    }
}

/// A rerun recording of the world's run at `path`, its folder made as `fulcrum run --out`
/// makes its own.
fn open_recording(path: &Path, name: &str, state: &WorldState) -> PyResult<RrdRecorder> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!(
                "record = {}: cannot create the folder {}: {e}",
                path.display(),
                dir.display()
            ))
        })?;
    }
    let text = toml::to_string(state.scene.scene()).map_err(|e| runtime(&e))?;
    RrdRecorder::new(
        &RrdTarget::File(path.to_path_buf()),
        name,
        &text,
        &state.world,
        RecordOptions::default(),
    )
    .map_err(|e| runtime(&e))
}

/// `columns`, if a run of `seconds` fits them in memory. They stay in memory: a run whose
/// columns cannot be allocated is refused with a MemoryError saying what it needs, before
/// anything runs (not an abort halfway).
fn columns_that_fit(columns: StepColumns, world: &World, seconds: f64) -> PyResult<StepColumns> {
    let steps = Runner::for_duration(world, seconds).steps();
    let bytes = columns.bytes_for(steps);
    let allocatable = bytes.is_some_and(|b| Vec::<u8>::new().try_reserve_exact(b).is_ok());
    if !allocatable {
        return Err(pyo3::exceptions::PyMemoryError::new_err(format!(
            "World.run(seconds={}): the {steps} steps' columns need {} GB in memory, more than can be allocated here; run shorter pieces (each run() continues the world), or record=… to a file",
            fulcrum_sim::scene::number_text(seconds),
            bytes.map_or("over 1e10".into(), |b| format!("{:.1}", b as f64 / 1e9)),
        )));
    }
    Ok(columns)
}

fn columns_dict<'py>(py: Python<'py>, columns: StepColumns) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, column) in columns.into_columns() {
        match column {
            Column::Numbers(v) => d.set_item(name, PyArray1::from_vec(py, v))?,
            Column::Text(v) => d.set_item(name, v)?,
        }
    }
    Ok(d)
}

#[pymethods]
impl PyWorld {
    /// Builds the world of `scene` with `seed` (the scene's own without one). `body_wall`: a
    /// Python body-wall model instead of the scene's `[body_wall]`; `hand`: a Python hand
    /// instead of the scene's `[agent]` (see the package's documentation for their methods).
    #[new]
    #[pyo3(signature = (scene, seed = None, body_wall = None, hand = None))]
    fn new(
        py: Python<'_>,
        scene: &PyScene,
        seed: Option<u64>,
        body_wall: Option<Py<PyAny>>,
        hand: Option<Py<PyAny>>,
    ) -> PyResult<Self> {
        for (obj, method, what) in [(&body_wall, "wrench", "body_wall"), (&hand, "act", "hand")] {
            if let Some(o) = obj
                && !o.bind(py).hasattr(method)?
            {
                return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "{what} must have a `{method}` method"
                )));
            }
        }
        let seed = seed.unwrap_or(scene.scene.seed);
        let state = WorldState::build(py, &scene.scene, seed, body_wall, hand)?;
        Ok(Self {
            state: Mutex::new(state),
        })
    }

    /// One control period. `hand_force` (N, three numbers): the hand's force on the handle
    /// for this step, instead of the scene's hand; `wrist_target` (m): the controller's wrist
    /// target for this step, instead of the scene's. Raises `SimulationError` if the step
    /// diverged, or a Python model's exception.
    #[pyo3(signature = (hand_force = None, wrist_target = None))]
    fn step(
        &self,
        py: Python<'_>,
        hand_force: Option<&Bound<'_, PyAny>>,
        wrist_target: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyStepReport> {
        let input = step_input(hand_force, wrist_target)?;
        let mut state = self.lock()?;
        let report = state.step(py, &input)?;
        let labels = Labels {
            fulcra: &state.fulcrum_labels,
            tips: &state.tip_labels,
            fixtures: &state.fixture_names,
        };
        Ok(PyStepReport::new(report, &state.world, labels))
    }

    /// Runs `seconds` of simulated time (the scene's duration without it) through the
    /// engine's driver, without Python in the loop (unless a Python model or hand is), the GIL
    /// released. Returns the per-step columns, exactly the CLI's `<scene>.csv` columns (a
    /// missing value is NaN), as numpy arrays (text columns as lists). `record`: also write a
    /// rerun recording there, as `fulcrum run` does. Ctrl-C stops the run cleanly (the
    /// recording is closed) and raises `KeyboardInterrupt`.
    #[pyo3(signature = (seconds = None, record = None))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        seconds: Option<f64>,
        record: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut state = self.lock()?;
        let seconds = match seconds {
            Some(s) => fulcrum_sim::scene::SimDuration::new(s)
                .map_err(|e| bad_argument("seconds", e.value, e.requirement))?
                .get(),
            None => state.scene.duration.get(),
        };
        let name = state.scene.name_or(&state.path);
        let mut recorder = match &record {
            Some(path) => Some(open_recording(path, &name, &state)?),
            None => None,
        };
        let interrupted = Arc::new(AtomicBool::new(false));
        let columns = StepColumns::new(&state.world);
        let mut columns = columns_that_fit(columns, &state.world, seconds)?;
        let mut guard = PythonGuard {
            errors: state.errors.clone(),
            interrupted: interrupted.clone(),
            signal: None,
            last_check: Instant::now(),
        };
        let state_ref = &mut *state;
        let result: Result<RunOutcome, ExperimentError> = py.detach(|| {
            let runner = Runner::for_duration(&state_ref.world, seconds);
            let mut observers: Vec<&mut dyn Observer<ExperimentError>> =
                vec![&mut columns, &mut guard];
            if let Some(r) = recorder.as_mut() {
                observers.push(r);
            }
            runner.run(&mut state_ref.world, &mut observers)
        });
        let outcome = result.map_err(|e| runtime(&e))?;
        if let Some(e) = state.errors.take(
            py,
            outcome.steps,
            state.world.steps() as f64 * state.world.dt(),
        ) {
            return Err(e);
        }
        if let Some(e) = guard.signal.take() {
            return Err(e);
        }
        if let StopCause::Diverged { step, t, quantity } = outcome.stop {
            return Err(diverged(py, &name, step, t, quantity));
        }
        state.stop = outcome.stop.early_end();
        columns_dict(py, columns)
    }

    /// Builds the world again from its scene, with `seed` (the same seed as before without
    /// one): the same seed gives the same numbers, bit for bit.
    #[pyo3(signature = (seed = None))]
    fn reset(&self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        let mut state = self.lock()?;
        let seed = seed.unwrap_or(state.seed);
        state.rebuild(py, seed)
    }

    /// Simulated time, s.
    #[getter]
    fn t(&self) -> PyResult<f64> {
        let s = self.lock()?;
        Ok(s.world.steps() as f64 * s.world.dt())
    }

    /// Steps done.
    #[getter]
    fn steps(&self) -> PyResult<u64> {
        Ok(self.lock()?.world.steps())
    }

    /// Control period, s.
    #[getter]
    fn dt(&self) -> PyResult<f64> {
        Ok(self.lock()?.world.dt())
    }

    /// The seed the world was built with.
    #[getter]
    fn seed(&self) -> PyResult<u64> {
        Ok(self.lock()?.seed)
    }

    /// The URDF names of the arm's movable joints, in the order of `joint_positions`.
    #[getter]
    fn joint_names(&self) -> PyResult<Vec<String>> {
        Ok(self
            .lock()?
            .world
            .joint_names()
            .map(str::to_owned)
            .collect())
    }

    /// The true joint angles after the last step (the start pose before the first), rad.
    #[getter]
    fn joint_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(
            py,
            self.lock()?.world.joint_positions(),
        ))
    }

    /// The true joint velocities after the last step, rad/s.
    #[getter]
    fn joint_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(
            py,
            self.lock()?.world.joint_velocities(),
        ))
    }

    /// Why the last `run()` ended before its duration, in words (`"instrument out at t = … s
    /// (insertion depth … m)"`, `"the hand stopped: fully-inserted"`, …), or `None` when it ran its duration
    /// (or no `run()` has run since the world was built or reset).
    #[getter]
    fn stop(&self) -> PyResult<Option<String>> {
        Ok(self.lock()?.stop.clone())
    }

    /// Labels of the fulcrum estimates, in the columns' order.
    #[getter]
    fn estimator_labels(&self) -> PyResult<Vec<String>> {
        Ok(self.lock()?.fulcrum_labels.to_vec())
    }

    /// Labels of the tip estimates (`raw`, `filtered`, then one per fulcrum estimate).
    #[getter]
    fn tip_labels(&self) -> PyResult<Vec<String>> {
        Ok(self.lock()?.tip_labels.to_vec())
    }

    /// The column names of `run()`'s result (the CLI's CSV header).
    #[getter]
    fn columns(&self) -> PyResult<Vec<String>> {
        Ok(fulcrum_experiments::observers::step_header(
            &self.lock()?.world,
        ))
    }

    fn __repr__(&self) -> PyResult<String> {
        let s = self.lock()?;
        Ok(format!(
            "World({:?}, seed={}, t={})",
            s.scene.name_or(&s.path),
            s.seed,
            s.world.steps() as f64 * s.world.dt()
        ))
    }
}
