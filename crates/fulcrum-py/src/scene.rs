//! `fulcrum.Scene`: a validated scene file, changed by dotted paths.

use crate::errors::{scene_error, scene_only_error};
use fulcrum_sim::scene::{CompiledScene, Scene, SceneError};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt, PyString};
use std::path::PathBuf;

/// A scene: the TOML file's content, validated, and the file it came from (relative paths in it,
/// such as the URDF, resolve against that file's folder).
#[pyclass(name = "Scene", module = "fulcrum", from_py_object)]
#[derive(Clone)]
pub struct PyScene {
    pub(crate) scene: CompiledScene,
    pub(crate) path: PathBuf,
}

/// A Python value as a TOML value (bool, int, float or str).
pub(crate) fn toml_value(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        // TOML's integers are 64-bit signed: a larger one is a bad value, not an overflow.
        return match v.extract::<i64>() {
            Ok(i) => Ok(toml::Value::Integer(i)),
            Err(_) => Err(PyValueError::new_err(format!(
                "{} is invalid: it must be an integer in [-2^63, 2^63 - 1] (a TOML integer)",
                v.str()?
            ))),
        };
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    // numpy scalars and other numbers: as a float.
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(PyTypeError::new_err(format!(
        "a scene value must be a bool, int, float or str, not {}",
        v.get_type().name()?
    )))
}

fn python_value(py: Python<'_>, v: &toml::Value) -> PyResult<Py<PyAny>> {
    Ok(match v {
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any().unbind(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        toml::Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        other => other.to_string().into_pyobject(py)?.into_any().unbind(),
    })
}

#[pymethods]
impl PyScene {
    /// Reads and validates a scene file (raises `SceneError` naming the file, field and value).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let scene = Scene::load(&path).map_err(|e| scene_only_error(py, &e))?;
        Ok(Self { scene, path })
    }

    /// Reads a scene from TOML text; `path` is where it is taken to live (relative paths in it
    /// resolve against its folder).
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str, path: PathBuf) -> PyResult<Self> {
        let mut scene = Scene::parse(text, &path).map_err(|e| scene_only_error(py, &e))?;
        scene
            .resolve_files(&path)
            .map_err(|e| scene_only_error(py, &e))?;
        let scene = scene.compile(&path).map_err(|e| scene_only_error(py, &e))?;
        Ok(Self { scene, path })
    }

    /// Sets the value at a dotted path (`body_wall.lateral.stiffness`,
    /// `estimators.dong.0.buffer_len`): the same paths and checks as `fulcrum sweep --set`. The
    /// scene is validated whole; on an error it is left unchanged.
    fn set(&mut self, py: Python<'_>, path: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = toml_value(value).map_err(|e| {
            if e.is_instance_of::<PyValueError>(py) {
                PyValueError::new_err(format!("{}: {path} = {}", self.path.display(), e.value(py)))
            } else {
                e
            }
        })?;
        self.scene = self
            .scene
            .with_values(&[(path, &v)], &self.path)
            .map_err(|e| match &e {
                // A value of another type than the scene's (text for a number): a TypeError,
                // with the CLI's message.
                SceneError::Override { error, .. } if error.wrong_type => {
                    PyTypeError::new_err(e.to_string())
                }
                _ => scene_only_error(py, &e),
            })?;
        Ok(())
    }

    /// The value at a dotted path (as the TOML holds it: bool, int, float or str).
    fn get(&self, py: Python<'_>, path: &str) -> PyResult<Py<PyAny>> {
        let tree = toml::Value::try_from(self.scene.scene())
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        let mut node = &tree;
        for part in path.split('.') {
            let next = match node {
                toml::Value::Table(t) => t.get(part),
                toml::Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
                _ => None,
            };
            node = next.ok_or_else(|| {
                scene_error(
                    py,
                    format!(
                        "{}: {path}: no such value in the scene",
                        self.path.display()
                    ),
                    &self.path,
                    Some(path.to_owned()),
                    None,
                )
            })?;
        }
        python_value(py, node)
    }

    /// The scene as TOML text (what `Scene.from_toml` reads back to the same scene).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(self.scene.scene())
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// The scene file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The scene's name (`name`, or the file stem): the stem of its outputs.
    #[getter]
    fn name(&self) -> String {
        self.scene.name_or(&self.path)
    }

    /// Control period, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.scene.dt.get()
    }

    /// Simulated duration of a run, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.scene.duration.get()
    }

    /// The scene's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.scene.seed
    }

    /// Pickling goes through the scene's TOML and its path (`Scene.from_toml`): the same
    /// scene, seed included, in another process (SubprocVecEnv, AsyncVectorEnv, Ray).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String, PathBuf))> {
        let from_toml = py.get_type::<PyScene>().getattr("from_toml")?;
        Ok((from_toml, (self.to_toml()?, self.path.clone())))
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene({:?}, name={:?}, dt={}, duration={})",
            self.path.display().to_string(),
            self.name(),
            self.scene.dt,
            self.scene.duration
        )
    }
}
