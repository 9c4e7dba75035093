//! `fulcrum.StepReport`: what one step of a `fulcrum.World` did, as Python reads it.

use fulcrum_sim::world::{StepReport, WallReport, World};
use nalgebra::{Point3, Vector3};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

fn array3<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

fn opt_point<'py>(py: Python<'py>, p: &Option<Point3<f64>>) -> Option<Bound<'py, PyArray1<f64>>> {
    p.as_ref().map(|p| array3(py, p.coords.as_slice()))
}

/// The labels a step report names its values by: the fulcrum outputs and the tips (in the
/// estimator bank's order) and the `[[fixtures]]` (in file order).
pub(crate) struct Labels<'a> {
    pub fulcra: &'a Arc<[String]>,
    pub tips: &'a Arc<[String]>,
    pub fixtures: &'a Arc<[String]>,
}

/// What one step did: the truth, what the robot measured, every estimate, the forces. Arrays
/// are world frame, SI (m, N, N·m); a missing value is `None` (an estimate not yet available)
/// or NaN (a sample the sensors dropped).
#[pyclass(name = "StepReport", module = "fulcrum", frozen)]
pub struct PyStepReport {
    report: StepReport,
    fulcrum: Vec<Option<Point3<f64>>>,
    tips: Vec<Option<Point3<f64>>>,
    fulcrum_labels: Arc<[String]>,
    tip_labels: Arc<[String]>,
    /// Each `[[fixtures]]` table's report, in file order (named by `fixture_names`).
    fixtures: Vec<WallReport>,
    /// Each fixture's contact force on the true instrument (`None` without a collider).
    contacts: Vec<Option<Vector3<f64>>>,
    fixture_names: Arc<[String]>,
}

impl PyStepReport {
    /// The report of `world`'s last step, with the world's labels (a `WorldState`'s).
    pub(crate) fn new(report: StepReport, world: &World, labels: Labels<'_>) -> Self {
        let bank = world.estimators();
        Self {
            report,
            fulcrum: bank.outputs().iter().map(|o| o.fulcrum_world).collect(),
            tips: bank.tips().map(|(_, t)| t).collect(),
            fulcrum_labels: labels.fulcra.clone(),
            tip_labels: labels.tips.clone(),
            fixtures: world.fixtures().iter().map(|f| *f.report()).collect(),
            contacts: world
                .fixtures()
                .iter()
                .map(|f| {
                    f.has_collider().then(|| {
                        f.instrument_contact()
                            .map_or_else(Vector3::zeros, |c| c.force_world)
                    })
                })
                .collect(),
            fixture_names: labels.fixtures.clone(),
        }
    }
}

#[pymethods]
impl PyStepReport {
    /// Steps done after this one (1 after the first step).
    #[getter]
    fn step(&self) -> u64 {
        self.report.step
    }
    /// Time at the end of the step, s.
    #[getter]
    fn t(&self) -> f64 {
        self.report.t
    }
    /// Measured wrist position `p~`, m (NaN if the sample was dropped).
    #[getter]
    fn wrist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array3(py, self.report.sample.p_world.as_slice())
    }
    /// Measured instrument direction `i~` (NaN if the sample was dropped).
    #[getter]
    fn direction<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array3(py, self.report.sample.dir_world.as_slice())
    }
    /// True wrist, m.
    #[getter]
    fn true_wrist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array3(py, self.report.truth.wrist_world.coords.as_slice())
    }
    /// True tip, m.
    #[getter]
    fn true_tip<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array3(py, self.report.truth.tip_world.coords.as_slice())
    }
    /// True fulcrum (the incision), m.
    #[getter]
    fn true_fulcrum<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array3(py, self.report.truth.incision_world.coords.as_slice())
    }
    /// The body wall's force on the instrument, N.
    #[getter]
    fn body_wall_force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array3(py, self.report.body_wall_force_world.as_slice())
    }
    /// The body wall's lateral deflection, m.
    #[getter]
    fn body_wall_deflection(&self) -> f64 {
        self.report.body_wall_deflection
    }
    /// Signed insertion depth along the shaft, m: instrument beyond the incision (≤ 0: the tip
    /// is above it, out of the body).
    #[getter]
    fn insertion_depth(&self) -> f64 {
        self.report.insertion_depth
    }
    /// Does the trocar hold the shaft? False once the instrument has left the body (the body
    /// wall then exerts nothing) until a re-insertion (`incision.reinsertion_radius`).
    #[getter]
    fn inserted(&self) -> bool {
        self.report.inserted
    }
    /// Joint torques commanded, N·m.
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array3(py, &self.report.torques)
    }
    /// The controller's wrist target, m (None without one).
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        opt_point(py, &self.report.target_world)
    }
    /// The hand's force on the handle, N (None without a hand).
    #[getter]
    fn hand_force<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.report
            .hand
            .as_ref()
            .map(|h| array3(py, h.force_world.as_slice()))
    }
    /// The hand's task phase (`warmup`, `approach`, `settle`, `slide`, `external`, `done`).
    #[getter]
    fn hand_phase(&self) -> Option<&'static str> {
        self.report.hand.as_ref().map(|h| h.phase.name())
    }
    /// Why the hand let go on this step (`fully-inserted`, `unsafe`, …), else None.
    #[getter]
    fn hand_stop(&self) -> Option<&'static str> {
        self.report
            .hand
            .as_ref()
            .and_then(|h| h.stop.as_ref())
            .map(|s| s.name())
    }
    /// The true tip's depth below the virtual wall, m (negative above it; None without one).
    #[getter]
    fn wall_penetration_true(&self) -> Option<f64> {
        self.report.wall.as_ref().map(|w| w.true_penetration)
    }
    /// The rendered tip estimate's depth below the wall, m.
    #[getter]
    fn wall_penetration_estimated(&self) -> Option<f64> {
        self.report
            .wall
            .as_ref()
            .and_then(|w| w.estimated_penetration)
    }
    /// The virtual wall's force rendered at the handle, N.
    #[getter]
    fn haptic_force<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.report
            .wall
            .as_ref()
            .map(|w| array3(py, w.haptic_force_world.as_slice()))
    }
    /// Each fixture's true-tip penetration by name, m (positive inside; `{}` without fixtures).
    #[getter]
    fn fixture_penetration_true<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, r) in self.fixture_names.iter().zip(&self.fixtures) {
            d.set_item(name, r.true_penetration)?;
        }
        Ok(d)
    }
    /// Each fixture's penetration of the tip estimate it is rendered at, m (None before one).
    #[getter]
    fn fixture_penetration_estimated<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, r) in self.fixture_names.iter().zip(&self.fixtures) {
            d.set_item(name, r.estimated_penetration)?;
        }
        Ok(d)
    }
    /// Each fixture's force rendered at the handle, N.
    #[getter]
    fn fixture_haptic_force<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, r) in self.fixture_names.iter().zip(&self.fixtures) {
            d.set_item(name, array3(py, r.haptic_force_world.as_slice()))?;
        }
        Ok(d)
    }
    /// Each collider fixture's contact force on the true instrument by name, N (`[fixtures.collider]`;
    /// the fixtures without one are not in it).
    #[getter]
    fn fixture_contact_force<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, c) in self.fixture_names.iter().zip(&self.contacts) {
            if let Some(f) = c {
                d.set_item(name, array3(py, f.as_slice()))?;
            }
        }
        Ok(d)
    }
    /// Every fulcrum estimate by label (`ekf`, `dong20+refined`, …), m; None before the first.
    #[getter]
    fn fulcrum<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (l, p) in self.fulcrum_labels.iter().zip(&self.fulcrum) {
            d.set_item(l, opt_point(py, p))?;
        }
        Ok(d)
    }
    /// Every tip estimate by label (`raw`, `filtered`, then one per fulcrum output), m.
    #[getter]
    fn tips<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (l, p) in self.tip_labels.iter().zip(&self.tips) {
            d.set_item(l, opt_point(py, p))?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("StepReport(step={}, t={})", self.report.step, self.report.t)
    }
}
