//! Body-wall models and hands written in Python, as the engine's [`BodyWall`] and [`HandAgent`].
//!
//! The engine calls them from Rust with the GIL re-acquired. A Python exception cannot cross
//! the engine's trait methods, so it is kept in an [`ErrorSlot`] (the model returns a zero
//! force for the rest of that step) and the world raises it, with a note naming the step and
//! the method, as soon as that step is over.

use fulcrum_sim::agent::{HandAction, HandAgent, HandPhase, Perception, StopReason};
use fulcrum_sim::body_wall::{BodyWall, BodyWallWrench, ImplicitLateral, ShaftState};
use nalgebra::{Point3, Vector3};
use numpy::PyArray1;
use pyo3::prelude::*;
use std::sync::{Arc, Mutex};

/// The first Python exception raised by a model or a hand during a step, and where.
#[derive(Clone, Default)]
pub(crate) struct ErrorSlot(Arc<Mutex<Option<(PyErr, &'static str)>>>);

impl ErrorSlot {
    fn put(&self, err: PyErr, site: &'static str) {
        let mut slot = self.0.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some((err, site));
        }
    }

    /// The exception, if one was raised, with a note naming the step.
    pub(crate) fn take(&self, py: Python<'_>, step: u64, t: f64) -> Option<PyErr> {
        let (err, site) = self.0.lock().unwrap_or_else(|p| p.into_inner()).take()?;
        let _ = err.add_note(
            py,
            format!("raised by {site} during step {step} (t = {t} s) of the fulcrum world"),
        );
        Some(err)
    }

    pub(crate) fn is_set(&self) -> bool {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).is_some()
    }
}

fn vec3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

fn point3<'py>(py: Python<'py>, p: &Point3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, p.coords.as_slice())
}

/// Three finite floats from any sequence or array.
pub(crate) fn extract_vec3(v: &Bound<'_, PyAny>, what: &str) -> PyResult<Vector3<f64>> {
    let xs: Vec<f64> = v.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "{what} must be three numbers, got {}",
            v.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    })?;
    match xs.as_slice() {
        [x, y, z] if xs.iter().all(|c| c.is_finite()) => Ok(Vector3::new(*x, *y, *z)),
        _ => Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{what} must be three finite numbers, got {xs:?}"
        ))),
    }
}

/// The shaft relative to the incision (world frame, SI), what a body-wall model sees.
#[pyclass(name = "ShaftState", module = "fulcrum", frozen)]
pub struct PyShaftState {
    pub(crate) s: ShaftState,
}

#[pymethods]
impl PyShaftState {
    /// The incision point, m.
    #[getter]
    fn incision<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        point3(py, &self.s.incision_world)
    }
    /// The incision's velocity, m/s.
    #[getter]
    fn incision_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.s.incision_velocity_world)
    }
    /// The wrist (a point on the axis), m.
    #[getter]
    fn wrist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        point3(py, &self.s.wrist_world)
    }
    /// Unit direction of the axis, wrist towards tip.
    #[getter]
    fn direction<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.s.dir_world.into_inner())
    }
    /// Velocity of the instrument's material point at the crossing, m/s.
    #[getter]
    fn crossing_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.s.crossing_velocity_world)
    }
    /// Angular velocity of the instrument, rad/s.
    #[getter]
    fn angular_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.s.angular_velocity_world)
    }
    /// Where the axis crosses the wall (the point of the axis closest to the incision), m.
    fn crossing<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        point3(py, &self.s.crossing_world())
    }
    /// Crossing minus incision: the wall's lateral deflection, ⟂ to the axis, m.
    fn lateral_offset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.s.lateral_offset())
    }
    /// Lateral velocity of the shaft relative to the wall, m/s.
    fn lateral_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.s.lateral_velocity())
    }
    /// Sliding velocity along the axis (positive: inserting), m/s.
    fn axial_velocity(&self) -> f64 {
        self.s.axial_velocity()
    }
    /// Distance from the wrist to the crossing along the axis, m.
    fn depth(&self) -> f64 {
        self.s.depth()
    }
}

/// A body-wall model written in Python: an object with `wrench(shaft_state, dt)` returning the
/// force on the instrument at the crossing point (N, three numbers) or a pair `(force,
/// torque)`; optionally `advance(shaft_state, dt)`, `stored_energy(shaft_state)` (J) and
/// `reset()`. All explicit: a stiff model (kN/m) needs more physics substeps.
pub(crate) struct PyBodyWall {
    obj: Py<PyAny>,
    errors: ErrorSlot,
}

impl PyBodyWall {
    pub(crate) fn new(obj: Py<PyAny>, errors: ErrorSlot) -> Self {
        Self { obj, errors }
    }

    fn call_wrench(&self, py: Python<'_>, s: &ShaftState, dt: f64) -> PyResult<BodyWallWrench> {
        let state = Bound::new(py, PyShaftState { s: *s })?;
        let out = self.obj.bind(py).call_method1("wrench", (state, dt))?;
        if let Ok((f, t)) = out.extract::<(Bound<'_, PyAny>, Bound<'_, PyAny>)>()
            && f.len().is_ok_and(|n| n == 3)
        {
            return Ok(BodyWallWrench {
                force_world: extract_vec3(&f, "wrench()'s force")?,
                torque_world: extract_vec3(&t, "wrench()'s torque")?,
            });
        }
        Ok(BodyWallWrench {
            force_world: extract_vec3(&out, "wrench()'s force")?,
            torque_world: Vector3::zeros(),
        })
    }
}

impl BodyWall for PyBodyWall {
    fn wrench(&self, shaft: &ShaftState, dt: f64) -> BodyWallWrench {
        if self.errors.is_set() {
            return BodyWallWrench::default();
        }
        Python::attach(|py| match self.call_wrench(py, shaft, dt) {
            Ok(w) => w,
            Err(e) => {
                self.errors.put(e, "body_wall.wrench()");
                BodyWallWrench::default()
            }
        })
    }

    fn advance(&mut self, shaft: &ShaftState, dt: f64) {
        if self.errors.is_set() {
            return;
        }
        Python::attach(|py| {
            let obj = self.obj.bind(py);
            if !obj.hasattr("advance").unwrap_or(false) {
                return;
            }
            let r = Bound::new(py, PyShaftState { s: *shaft })
                .and_then(|state| obj.call_method1("advance", (state, dt)));
            if let Err(e) = r {
                self.errors.put(e, "body_wall.advance()");
            }
        })
    }

    fn stored_energy(&self, shaft: &ShaftState) -> f64 {
        Python::attach(|py| {
            let obj = self.obj.bind(py);
            if !obj.hasattr("stored_energy").unwrap_or(false) {
                return 0.0;
            }
            let r = Bound::new(py, PyShaftState { s: *shaft })
                .and_then(|state| obj.call_method1("stored_energy", (state,)))
                .and_then(|v| v.extract::<f64>());
            r.unwrap_or_else(|e| {
                self.errors.put(e, "body_wall.stored_energy()");
                0.0
            })
        })
    }

    fn reset(&mut self) {
        Python::attach(|py| {
            let obj = self.obj.bind(py);
            if obj.hasattr("reset").unwrap_or(false)
                && let Err(e) = obj.call_method0("reset")
            {
                self.errors.put(e, "body_wall.reset()");
            }
        })
    }

    fn implicit_lateral(&self, _dt: f64) -> ImplicitLateral {
        ImplicitLateral::default()
    }
}

/// What a hand perceives at the start of a step (world frame, SI).
#[pyclass(name = "Perception", module = "fulcrum", frozen)]
pub struct PyPerception {
    pub(crate) p: Perception,
}

#[pymethods]
impl PyPerception {
    /// Time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.p.t
    }
    /// The handle (the wrist point), m.
    #[getter]
    fn handle<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        point3(py, &self.p.handle_world)
    }
    /// The handle's velocity, m/s.
    #[getter]
    fn handle_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.p.handle_velocity_world)
    }
    /// The incision as the person sees the port, m.
    #[getter]
    fn incision<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        point3(py, &self.p.incision_world)
    }
    /// The virtual wall's force the robot renders at the handle, N.
    #[getter]
    fn haptic_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.p.haptic_force_world)
    }
    /// The instrument tip as the person sees it on the endoscope, m.
    #[getter]
    fn tip<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        point3(py, &self.p.tip_world)
    }
}

/// A hand written in Python: an object with `act(perception)` returning the force on the
/// handle (N, three numbers) for the coming step, or `None` to let go (the run ends, reason
/// `released`).
pub(crate) struct PyHand {
    obj: Py<PyAny>,
    errors: ErrorSlot,
    released: bool,
}

impl PyHand {
    pub(crate) fn new(obj: Py<PyAny>, errors: ErrorSlot) -> Self {
        Self {
            obj,
            errors,
            released: false,
        }
    }
}

impl HandAgent for PyHand {
    fn act(&mut self, p: &Perception) -> HandAction {
        let idle = HandAction {
            force_world: Vector3::zeros(),
            phase: HandPhase::Done,
            stop: None,
        };
        if self.released || self.errors.is_set() {
            return idle;
        }
        Python::attach(|py| {
            let r = Bound::new(py, PyPerception { p: *p })
                .and_then(|perception| self.obj.bind(py).call_method1("act", (perception,)));
            match r {
                Ok(v) if v.is_none() => {
                    self.released = true;
                    HandAction::release(StopReason::Released)
                }
                Ok(v) => match extract_vec3(&v, "act()'s force") {
                    Ok(force_world) => HandAction {
                        force_world,
                        phase: HandPhase::External,
                        stop: None,
                    },
                    Err(e) => {
                        self.errors.put(e, "hand.act()");
                        idle
                    }
                },
                Err(e) => {
                    self.errors.put(e, "hand.act()");
                    idle
                }
            }
        })
    }
}
