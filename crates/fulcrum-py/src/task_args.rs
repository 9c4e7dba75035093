//! The Gymnasium environments' keyword arguments, checked into a [`TaskConfig`] (every
//! default is Rust's: Python passes what it was given, None for the rest).

use crate::errors::bad_argument;
use fulcrum_experiments::task::{ActionMode, ObservationUnits, Ranges, TaskConfig, TaskKind};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The task's settings from the Python environments' keyword arguments.
#[allow(clippy::too_many_arguments)]
pub(crate) fn config(
    task: &str,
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
) -> PyResult<TaskConfig> {
    let kind = match task {
        "haptic-wall" => TaskKind::HapticWall,
        "circle" => TaskKind::Circle,
        other => {
            return Err(bad_argument(
                "task",
                format!("{other:?}"),
                "haptic-wall or circle",
            ));
        }
    };
    // Every default is TaskConfig's (Rust): Python passes what it was given, None for the rest.
    let mut cfg = TaskConfig::new(kind);
    cfg.action = match action {
        None => cfg.action,
        Some("tip") => ActionMode::Tip,
        Some("hand") => ActionMode::Hand,
        Some("force") => ActionMode::Force,
        Some(other) => {
            return Err(bad_argument(
                "action",
                format!("{other:?}"),
                "\"tip\" (the velocity of the tip the hand aims at), \"hand\" (the hand's \
                 set-point velocity) or \"force\" (the force on the handle)",
            ));
        }
    };
    cfg.control_hz = control_hz.unwrap_or(cfg.control_hz);
    cfg.max_episode_steps = max_episode_steps;
    cfg.max_speed = max_speed.unwrap_or(cfg.max_speed);
    cfg.max_force = max_force.unwrap_or(cfg.max_force);
    cfg.max_offset = max_offset.unwrap_or(cfg.max_offset);
    cfg.estimator = estimator;
    cfg.warm_start = warm_start.unwrap_or(cfg.warm_start);
    cfg.scripted = scripted.unwrap_or(cfg.scripted);
    cfg.record = record;
    if let Some(r) = rewards {
        for (k, v) in r.iter() {
            let key: String = k.extract()?;
            let value: f64 = v.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "rewards[{key:?}] must be a number, not {}",
                    v.get_type()
                        .name()
                        .map_or_else(|_| "?".into(), |n| n.to_string())
                ))
            })?;
            set_reward(&mut cfg, &key, value)?;
        }
    }
    extras(&mut cfg, randomize, observation, response_time)?;
    Ok(cfg)
}

/// The `-v2` tasks' arguments: `observation`, `response_time`, `randomize`.
fn extras(
    cfg: &mut TaskConfig,
    randomize: Option<&Bound<'_, PyAny>>,
    observation: Option<&str>,
    response_time: Option<f64>,
) -> PyResult<()> {
    cfg.observation = match observation {
        None | Some("si") => ObservationUnits::Si,
        Some("scaled") => ObservationUnits::Scaled,
        Some(other) => {
            return Err(bad_argument(
                "observation",
                format!("{other:?}"),
                "\"si\" (m, N, m/s) or \"scaled\" (each group in the unit of its typical size)",
            ));
        }
    };
    cfg.response_time = response_time.unwrap_or(cfg.response_time);
    cfg.randomize = match randomize {
        None => None,
        Some(r) => ranges(r)?,
    };
    Ok(())
}

/// `randomize`: False (the scene as written), True (the default ranges) or a dict of
/// ranges by name, each `[lo, hi]` (the others the defaults).
fn ranges(r: &Bound<'_, PyAny>) -> PyResult<Option<Ranges>> {
    // (A bool, or numpy's: `extract` takes both.)
    if !r.is_instance_of::<PyDict>()
        && let Ok(b) = r.extract::<bool>()
    {
        return Ok(b.then(Ranges::default));
    }
    let Ok(d) = r.cast::<PyDict>() else {
        return Err(PyTypeError::new_err(format!(
            "randomize must be True, False or a dict of ranges, not {}",
            r.get_type()
                .name()
                .map_or_else(|_| "?".into(), |n| n.to_string())
        )));
    };
    let mut ranges = Ranges::default();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "randomize's keys must be names (str), not {}",
                k.repr().map_or_else(|_| "?".into(), |n| n.to_string())
            ))
        })?;
        let pair = v
            .extract::<Vec<f64>>()
            .ok()
            .filter(|p| p.len() == 2)
            .ok_or_else(|| {
                PyTypeError::new_err(format!(
                    "randomize[{key:?}] must be a pair of numbers [lo, hi], not {}",
                    v.repr().map_or_else(|_| "?".into(), |n| n.to_string())
                ))
            })?;
        ranges
            .set(&key, pair[0], pair[1])
            .map_err(PyValueError::new_err)?;
    }
    Ok(Some(ranges))
}

/// The reward weights a user may set, by name (the README's table).
pub(crate) const REWARD_KEYS: [&str; 12] = [
    "progress_per_m",
    "contact_low",
    "contact_high",
    "penetration_per_m_s",
    "vibration_free",
    "vibration_per_n_s",
    "force_free",
    "force_per_n_s",
    "breakthrough",
    "contact_share",
    "success",
    "failure",
];

fn set_reward(cfg: &mut TaskConfig, key: &str, v: f64) -> PyResult<()> {
    // Lengths (m) and the share have physical ranges; weights are bounded.
    let (lo, hi, what) = match key {
        "contact_low" | "contact_high" => (-0.1, 0.1, "in [-0.1, 0.1] m"),
        "breakthrough" | "error_cap" | "success_error" => (1e-6, 1.0, "in [1e-6, 1] m"),
        "contact_share" => (0.0, 1.0, "in [0, 1]"),
        _ => (-1e6, 1e6, "finite, within ±1e6"),
    };
    if !(lo..=hi).contains(&v) {
        return Err(bad_argument(
            &format!("rewards[{key:?}]"),
            fulcrum_sim::scene::number_text(v),
            what,
        ));
    }
    let h = &mut cfg.haptic;
    let c = &mut cfg.circle;
    match (cfg.kind, key) {
        (TaskKind::HapticWall, "progress_per_m") => h.progress_per_m = v,
        (TaskKind::HapticWall, "contact_low") => h.contact_band[0] = v,
        (TaskKind::HapticWall, "contact_high") => h.contact_band[1] = v,
        (TaskKind::HapticWall, "penetration_per_m_s") => h.penetration_per_m_s = v,
        (TaskKind::HapticWall, "vibration_free") => h.vibration_free = v,
        (TaskKind::HapticWall, "vibration_per_n_s") => h.vibration_per_n_s = v,
        (TaskKind::HapticWall, "force_free") => h.force_free = v,
        (TaskKind::HapticWall, "force_per_n_s") => h.force_per_n_s = v,
        (TaskKind::HapticWall, "breakthrough") => h.breakthrough = v,
        (TaskKind::HapticWall, "contact_share") => h.contact_share = v,
        (TaskKind::HapticWall, "success") => h.success = v,
        (TaskKind::HapticWall, "failure") => h.failure = v,
        (TaskKind::Circle, "progress_per_m") => c.progress_per_m = v,
        (TaskKind::Circle, "error_cap") => c.error_cap = v,
        (TaskKind::Circle, "failure") => c.failure = v,
        (TaskKind::Circle, "success_error") => c.success_error = v,
        _ => {
            let keys = match cfg.kind {
                TaskKind::HapticWall => REWARD_KEYS.join(", "),
                TaskKind::Circle => "progress_per_m, error_cap, failure, success_error".into(),
            };
            return Err(PyValueError::new_err(format!(
                "rewards[{key:?}] = {v} is invalid: the keys are {keys}"
            )));
        }
    }
    if cfg.haptic.contact_band[0] >= cfg.haptic.contact_band[1] {
        return Err(bad_argument(
            "rewards[\"contact_low\"]",
            cfg.haptic.contact_band[0],
            "below contact_high",
        ));
    }
    Ok(())
}
