//! Rust errors as Python exceptions, with the CLI's messages.

use fulcrum_sim::agent::HandError;
use fulcrum_sim::scene::SceneError as RustSceneError;
use fulcrum_sim::world::WorldError;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::path::Path;

create_exception!(
    fulcrum,
    SceneError,
    PyValueError,
    "A scene, its URDF or a value set on it is invalid. Attributes: `file` (the scene or URDF \
     file), `field` (the field as written, or None), `value` (the value as text, or None). The \
     message is the CLI's."
);

create_exception!(
    fulcrum,
    SimulationError,
    PyRuntimeError,
    "The simulation diverged (a non-finite or out-of-bounds state): the run stopped at `step` \
     (time `t`, s) because of `quantity`; every step before it was kept."
);

fn set_attrs(py: Python<'_>, err: &PyErr, attrs: &[(&str, Option<String>)]) -> PyErr {
    let value = err.value(py);
    for (name, v) in attrs {
        if let Err(e) = value.setattr(*name, v.clone()) {
            return e;
        }
    }
    err.clone_ref(py)
}

/// A [`SceneError`] with its attributes.
pub(crate) fn scene_error(
    py: Python<'_>,
    message: String,
    file: &Path,
    field: Option<String>,
    value: Option<String>,
) -> PyErr {
    let err = SceneError::new_err(message);
    set_attrs(
        py,
        &err,
        &[
            ("file", Some(file.display().to_string())),
            ("field", field),
            ("value", value),
        ],
    )
}

/// The Python exception for a scene that could not be loaded, changed or built.
pub(crate) fn world_error(py: Python<'_>, e: &WorldError, scene_file: &Path) -> PyErr {
    let message = fulcrum_sim::error_chain(e);
    let (file, field, value) = match e {
        WorldError::Scene(s) => scene_fields(s),
        WorldError::SceneRobot { scene, field, .. } => {
            (scene.clone(), Some((*field).to_owned()), None)
        }
        WorldError::Hand(HandError::Scene(s)) => scene_fields(s),
        WorldError::Hand(HandError::Live { scene, address, .. }) => (
            scene.clone(),
            Some("agent.address".into()),
            Some(address.clone()),
        ),
        WorldError::Hand(HandError::Replay { scene, file, .. }) => {
            (scene.clone(), Some("agent.file".into()), Some(file.clone()))
        }
        _ => (scene_file.to_owned(), None, None),
    };
    scene_error(py, message, &file, field, value)
}

fn scene_fields(e: &RustSceneError) -> (std::path::PathBuf, Option<String>, Option<String>) {
    match e {
        RustSceneError::Invalid {
            path, field, value, ..
        } => (path.clone(), Some(field.clone()), Some(value.clone())),
        RustSceneError::Override { path, error } => (
            path.clone(),
            Some(error.field.clone()),
            Some(error.value.clone()),
        ),
        RustSceneError::Expectation {
            path,
            index,
            field,
            value,
            ..
        } => (
            path.clone(),
            Some(format!("expect[{index}].{field}")),
            Some(value.clone()),
        ),
        RustSceneError::Table { path, at, .. } => (
            path.clone(),
            Some(
                at.split(':')
                    .next()
                    .unwrap_or("body_wall.lateral")
                    .to_owned(),
            ),
            None,
        ),
        RustSceneError::Fixture { path, at, .. } => (
            path.clone(),
            Some(at.split(" (").next().unwrap_or("fixtures").to_owned()),
            None,
        ),
        RustSceneError::Read { path, .. } | RustSceneError::Parse { path, .. } => {
            (path.clone(), None, None)
        }
        _ => (std::path::PathBuf::new(), None, None),
    }
}

/// The Python exception for a scene error alone.
pub(crate) fn scene_only_error(py: Python<'_>, e: &RustSceneError) -> PyErr {
    let (file, field, value) = scene_fields(e);
    scene_error(py, e.to_string(), &file, field, value)
}

/// A [`SimulationError`] for a run that diverged.
pub(crate) fn diverged(py: Python<'_>, scene: &str, step: u64, t: f64, quantity: &str) -> PyErr {
    let err = SimulationError::new_err(format!(
        "{scene}: the simulation diverged at step {step} (t = {t} s): {quantity} went non-finite or out of bounds; every step before it was kept"
    ));
    let value = err.value(py);
    for r in [
        value.setattr("step", step),
        value.setattr("t", t),
        value.setattr("quantity", quantity),
    ] {
        if let Err(e) = r {
            return e;
        }
    }
    err
}

/// A `ValueError` naming an argument, its value and what it must be.
pub(crate) fn bad_argument(name: &str, value: impl std::fmt::Display, requirement: &str) -> PyErr {
    PyValueError::new_err(format!(
        "{name} = {value} is invalid: it must be {requirement}"
    ))
}

/// A `RuntimeError` for anything else the engine reports (an output file, a recording).
pub(crate) fn runtime(e: &dyn std::error::Error) -> PyErr {
    PyRuntimeError::new_err(fulcrum_sim::error_chain(e))
}
