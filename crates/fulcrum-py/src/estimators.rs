//! The estimators on their own: `fulcrum.Ekf`, `fulcrum.DongLeastSquares`,
//! `fulcrum.Refinement`, `fulcrum.tip_through_fulcrum`, and `fulcrum.estimate` over arrays.

use crate::errors::bad_argument;
use crate::models::extract_vec3;
use crate::scene::toml_value;
use fulcrum_estimation::{
    DongLeastSquares, FulcrumEkf, FulcrumEstimator, FulcrumRefinement, Measurement, Sample,
    UpdateOutcome,
};
use fulcrum_experiments::Replay;
use fulcrum_experiments::writers::{Column, Columns};
use fulcrum_sim::EstimatorsConfig;
use fulcrum_sim::estimators::{DongConfig, EkfConfig};
use nalgebra::{Point3, Vector3};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;

/// A Python dict (or list, or value) as a TOML value.
fn toml_tree(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::map::Map::new();
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            if !v.is_none() {
                t.insert(key, toml_tree(&v)?);
            }
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = v.extract()?;
        return Ok(toml::Value::Array(
            items.iter().map(toml_tree).collect::<PyResult<_>>()?,
        ));
    }
    toml_value(v)
}

/// A configuration table from keyword arguments, with the TOML file's checks (an unknown key
/// is an error naming it).
fn config_from<T: serde::de::DeserializeOwned>(
    kwargs: Option<&Bound<'_, PyDict>>,
    what: &str,
) -> PyResult<T> {
    let tree = match kwargs {
        Some(k) => toml_tree(k.as_any())?,
        None => toml::Value::Table(Default::default()),
    };
    tree.try_into()
        .map_err(|e: toml::de::Error| PyValueError::new_err(format!("{what}: {e}")))
}

fn measurement(
    t: f64,
    p: &Bound<'_, PyAny>,
    i: &Bound<'_, PyAny>,
) -> PyResult<Option<Measurement>> {
    let p: Vec<f64> = p.extract()?;
    let i: Vec<f64> = i.extract()?;
    let (Ok(p), Ok(i)) = (<[f64; 3]>::try_from(p), <[f64; 3]>::try_from(i)) else {
        return Err(PyValueError::new_err("p and i must have three components"));
    };
    // A sample the estimators cannot use (NaN, out of range, zero direction) is skipped, as in
    // the engine: the estimate holds.
    Ok(Measurement::try_from_sample(&Sample {
        t,
        p_world: Vector3::from(p),
        dir_world: Vector3::from(i),
    })
    .ok())
}

/// Feeds one sample to `est`: its outcome, or `skipped` for a sample no estimator can use.
fn feed(
    est: &mut dyn FulcrumEstimator,
    t: f64,
    p: &Bound<'_, PyAny>,
    i: &Bound<'_, PyAny>,
) -> PyResult<&'static str> {
    Ok(match measurement(t, p, i)? {
        Some(m) => outcome_name(&est.update(&m)),
        None => "skipped",
    })
}

fn point<'py>(py: Python<'py>, p: Option<Point3<f64>>) -> Option<Bound<'py, PyArray1<f64>>> {
    p.map(|p| PyArray1::from_slice(py, p.coords.as_slice()))
}

fn outcome_name(o: &UpdateOutcome) -> &'static str {
    match o {
        UpdateOutcome::Updated => "updated",
        UpdateOutcome::Unchanged => "unchanged",
        UpdateOutcome::Rejected(_) => "rejected",
        _ => "unchanged",
    }
}

/// The paper's Extended Kalman Filter (eqs. 1–8). Keyword arguments are the `[estimators.ekf]`
/// table's keys (`angle_std_deg`, `fulcrum_process_std`, …), with its defaults.
#[pyclass(name = "Ekf", module = "fulcrum")]
pub struct PyEkf {
    ekf: FulcrumEkf,
}

#[pymethods]
impl PyEkf {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn new(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let config: EkfConfig = config_from(kwargs, "Ekf")?;
        let ekf = config
            .build()
            .map_err(|e| PyValueError::new_err(format!("Ekf: {e}")))?;
        Ok(Self { ekf })
    }

    /// Feeds the sample at `t` (s): wrist `p` (m) and instrument direction `i` (wrist towards
    /// tip, any length). Returns `updated`, `unchanged`, `rejected` or `skipped` (an invalid
    /// sample: NaN, out of range, zero direction).
    fn update(
        &mut self,
        t: f64,
        p: &Bound<'_, PyAny>,
        i: &Bound<'_, PyAny>,
    ) -> PyResult<&'static str> {
        feed(&mut self.ekf, t, p, i)
    }

    /// The fulcrum estimate, m (None before the first sample).
    #[getter]
    fn fulcrum<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        point(py, self.ekf.fulcrum_world())
    }

    /// The fulcrum estimate's 3×3 covariance, m² (None before the first sample).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.ekf.fulcrum_covariance_world().map(|c| {
            let rows: Vec<Vec<f64>> = (0..3)
                .map(|r| (0..3).map(|k| c[(r, k)]).collect())
                .collect();
            // Three rows of three: cannot fail.
            PyArray2::from_vec2(py, &rows).unwrap_or_else(|_| PyArray2::zeros(py, [3, 3], false))
        })
    }

    /// Forgets everything.
    fn reset(&mut self) {
        self.ekf.reset();
    }
}

/// The least-squares intersection of the last n instrument axes (Dong & Morel). Keyword
/// arguments are a `[[estimators.dong]]` table's keys (`buffer_len`, `min_conditioning`, …).
#[pyclass(name = "DongLeastSquares", module = "fulcrum")]
pub struct PyDong {
    dong: DongLeastSquares,
}

#[pymethods]
impl PyDong {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn new(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let config: DongConfig = config_from(kwargs, "DongLeastSquares")?;
        let dong = config
            .build()
            .map_err(|e| PyValueError::new_err(format!("DongLeastSquares: {e}")))?;
        Ok(Self { dong })
    }

    /// Feeds one sample, as [`Ekf.update`].
    fn update(
        &mut self,
        t: f64,
        p: &Bound<'_, PyAny>,
        i: &Bound<'_, PyAny>,
    ) -> PyResult<&'static str> {
        feed(&mut self.dong, t, p, i)
    }

    /// The fulcrum estimate, m (None until the buffer determines a point).
    #[getter]
    fn fulcrum<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        point(py, self.dong.fulcrum_world())
    }

    /// Forgets everything.
    fn reset(&mut self) {
        self.dong.reset();
    }
}

/// The fulcrum refinement (eqs. 9–11): pulls any fulcrum estimate onto the measured axis with
/// gain `gain` per sample (default 0.01).
#[pyclass(name = "Refinement", module = "fulcrum")]
pub struct PyRefinement {
    r: FulcrumRefinement,
}

#[pymethods]
impl PyRefinement {
    #[new]
    #[pyo3(signature = (gain = FulcrumRefinement::DEFAULT_GAIN))]
    fn new(gain: f64) -> PyResult<Self> {
        Ok(Self {
            r: FulcrumRefinement::new(gain).map_err(|e| {
                bad_argument(
                    "gain",
                    fulcrum_sim::scene::number_text(gain),
                    e.requirement(),
                )
            })?,
        })
    }

    /// Refines `fulcrum` (m) with the sample at `t`; returns the refined fulcrum (the last one
    /// if the sample is invalid, or None before any).
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        fulcrum: &Bound<'py, PyAny>,
        t: f64,
        p: &Bound<'py, PyAny>,
        i: &Bound<'py, PyAny>,
    ) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let f = Point3::from(extract_vec3(fulcrum, "fulcrum")?);
        Ok(match measurement(t, p, i)? {
            Some(m) => point(py, Some(self.r.update(&f, &m))),
            None => point(py, self.r.fulcrum_world()),
        })
    }

    /// Forgets the refined estimate.
    fn reset(&mut self) {
        self.r.reset();
    }
}

/// The tip through a fulcrum (eq. 12): `instrument_length` m from the wrist `p` along the line
/// to `fulcrum` (None if they coincide).
#[pyfunction]
pub fn tip_through_fulcrum<'py>(
    py: Python<'py>,
    p: &Bound<'py, PyAny>,
    fulcrum: &Bound<'py, PyAny>,
    instrument_length: f64,
) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
    if !(instrument_length > 0.0 && instrument_length <= 10.0) {
        return Err(bad_argument(
            "instrument_length",
            instrument_length,
            "in (0, 10] m",
        ));
    }
    let p = Point3::from(extract_vec3(p, "p")?);
    let f = Point3::from(extract_vec3(fulcrum, "fulcrum")?);
    Ok(point(
        py,
        fulcrum_estimation::tip_through_fulcrum(&p, &f, instrument_length),
    ))
}

fn estimators_config(config: Option<&Bound<'_, PyAny>>) -> PyResult<EstimatorsConfig> {
    let Some(c) = config else {
        return Ok(EstimatorsConfig::default());
    };
    if let Ok(d) = c.cast::<PyDict>() {
        return config_from(Some(d), "config");
    }
    let path: PathBuf = c.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(
            "config must be a dict (the [estimators] table) or the path of a TOML file with an [estimators] table",
        )
    })?;
    let file: fulcrum_experiments::EstimateConfigFile = fulcrum_experiments::read_toml(&path)
        .map_err(|e| PyValueError::new_err(fulcrum_sim::error_chain(&e)))?;
    Ok(file.estimators)
}

fn check_shape(a: &PyReadonlyArray2<'_, f64>, name: &str, n: usize) -> PyResult<()> {
    let shape = a.shape();
    if shape != [n, 3] {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape ({n}, 3), like t; it has {shape:?}"
        )));
    }
    Ok(())
}

/// Runs the configured estimators over arrays: `t` (n,), `p` (n, 3) wrist positions, `i`
/// (n, 3) instrument directions (NaN = missing). Returns a dict of arrays with the columns of
/// `fulcrum estimate`'s output (`t`, `ekf_x`, …, `tip_raw_x`, …): the same numbers as the CLI
/// on the same data. `config`: a dict shaped like the `[estimators]` table, or a TOML file.
#[pyfunction]
#[pyo3(signature = (t, p, i, config = None))]
pub fn estimate<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    p: PyReadonlyArray2<'py, f64>,
    i: PyReadonlyArray2<'py, f64>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let config = estimators_config(config)?;
    // Views with any strides (a DataFrame's `to_numpy()` is often column-major).
    let t = t.as_array();
    let n = t.len();
    check_shape(&p, "p", n)?;
    check_shape(&i, "i", n)?;
    let (p, i) = (p.as_array(), i.as_array());
    let mut replay =
        Replay::new(&config).map_err(|e| PyValueError::new_err(fulcrum_sim::error_chain(&e)))?;
    let mut columns = Columns::new(replay.header());
    py.detach(|| {
        for k in 0..n {
            let sample = Sample {
                t: t[k],
                p_world: Vector3::new(p[[k, 0]], p[[k, 1]], p[[k, 2]]),
                dir_world: Vector3::new(i[[k, 0]], i[[k, 1]], i[[k, 2]]),
            };
            columns.begin_row();
            // Line numbers as in a CSV with a header: row k is line k + 2.
            replay.push(k as u64 + 2, &sample, &mut columns);
            columns.end_row();
        }
    });
    let d = PyDict::new(py);
    if columns.rows() == 0 {
        for name in replay.header() {
            d.set_item(name, PyArray1::<f64>::zeros(py, 0, false))?;
        }
        return Ok(d);
    }
    for (name, column) in columns.into_columns() {
        if let Column::Numbers(v) = column {
            d.set_item(name, PyArray1::from_vec(py, v))?;
        }
    }
    Ok(d)
}
