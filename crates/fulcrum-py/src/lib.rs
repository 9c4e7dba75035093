//! # fulcrum-py
//!
//! The Python package `fulcrum`: scenes, worlds, the estimators and Gymnasium environments, on
//! the same engine as the CLI. Built by maturin (`pip install ./crates/fulcrum-py`); the Python
//! half (`python/fulcrum/`: the package, the environments, the type stubs) wraps this extension
//! module, `fulcrum._fulcrum`.
//!
//! Every run goes through the one driver ([`fulcrum_sim::run::Runner`]) or [`World::step_with`]
//! (one step, what the driver calls); the GIL is released while Rust runs; a Rust error becomes
//! a Python exception ([`SceneError`] with `file`, `field`, `value`; [`SimulationError`] with
//! `step`, `t`, `quantity`), and a Python model's or hand's exception comes back as itself with
//! a note naming the step.
//!
//! [`World::step_with`]: fulcrum_sim::world::World::step_with

mod bundled;
mod env_core;
mod errors;
mod estimators;
mod models;
mod scene;
mod step_report;
mod task_args;
mod vector;
mod world;

use pyo3::prelude::*;

pub use errors::{SceneError, SimulationError};

/// The extension module.
#[pymodule]
fn _fulcrum(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<world::PyWorld>()?;
    m.add_class::<step_report::PyStepReport>()?;
    m.add_class::<models::PyShaftState>()?;
    m.add_class::<models::PyPerception>()?;
    m.add_class::<estimators::PyEkf>()?;
    m.add_class::<estimators::PyDong>()?;
    m.add_class::<estimators::PyRefinement>()?;
    m.add_function(wrap_pyfunction!(estimators::estimate, m)?)?;
    m.add_function(wrap_pyfunction!(estimators::tip_through_fulcrum, m)?)?;
    m.add_class::<env_core::PyEnvCore>()?;
    m.add_class::<vector::PyVectorCore>()?;
    m.add_function(wrap_pyfunction!(bundled::bundled_scene, m)?)?;
    m.add_function(wrap_pyfunction!(bundled::bundled_scenes, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
