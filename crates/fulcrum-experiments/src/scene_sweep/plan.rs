//! The grid: every point built and checked (path, type, range, the world) before anything runs.

use super::*;
use crate::ExperimentError;
use crate::kinematic::run_seed;
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use std::collections::BTreeSet;
use std::path::Path;

/// One point of the grid, ready to run.
#[derive(Debug, Clone)]
pub struct GridPoint {
    /// 0-based.
    pub index: usize,
    /// The values of the swept parameters, as text.
    pub values: Vec<String>,
    /// The scene at this point.
    pub scene: Scene,
}

/// A checked sweep.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The spec it came from.
    pub spec: SweepSpec,
    /// Name of the outputs (the scene's).
    pub name: String,
    /// The grid.
    pub points: Vec<GridPoint>,
    /// Seed of each seed index.
    pub seeds: Vec<u64>,
}

impl SweepPlan {
    /// Total runs.
    pub fn runs(&self) -> usize {
        self.points.len() * self.seeds.len()
    }

    /// Runs of `shard` (all without one).
    pub fn runs_of(&self, shard: Option<Shard>) -> Vec<usize> {
        (0..self.runs())
            .filter(|r| shard.is_none_or(|s| s.owns(*r)))
            .collect()
    }
}

pub(crate) fn set_path(
    root: &mut toml::Value,
    path: &str,
    value: &toml::Value,
    scene: &Path,
) -> Result<(), ExperimentError> {
    let not_found = |prefix: &str| {
        ExperimentError::param(
            &format!("{}: --set {path}", scene.display()),
            prefix,
            "a path that exists in the scene (optional sections must be written in the scene to be swept)",
        )
    };
    let mut node = root;
    let mut walked = String::new();
    for part in path.split('.') {
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(part);
        node = match node {
            toml::Value::Table(t) => t.get_mut(part).ok_or_else(|| not_found(&walked))?,
            toml::Value::Array(a) => part
                .parse::<usize>()
                .ok()
                .and_then(|i| a.get_mut(i))
                .ok_or_else(|| not_found(&walked))?,
            _ => return Err(not_found(&walked)),
        };
    }
    let typed = match (&*node, value) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        (toml::Value::Integer(_), toml::Value::Integer(_))
        | (toml::Value::Float(_), toml::Value::Float(_))
        | (toml::Value::Boolean(_), toml::Value::Boolean(_))
        | (toml::Value::String(_), toml::Value::String(_)) => value.clone(),
        (old, new) => {
            return Err(ExperimentError::param(
                &format!("{}: --set {path}", scene.display()),
                value_text(new),
                match old {
                    toml::Value::Integer(_) => "an integer, like the scene's value",
                    toml::Value::Float(_) => "a number, like the scene's value",
                    toml::Value::Boolean(_) => "true or false, like the scene's value",
                    toml::Value::String(_) => "text, like the scene's value",
                    _ => "a single value (tables and arrays cannot be swept whole)",
                },
            ));
        }
    };
    *node = typed;
    Ok(())
}

/// The most seeds of a sweep.
pub const MAX_SEEDS: usize = 1_000_000;
/// The most runs (points × seeds) of a sweep.
pub const MAX_RUNS: usize = 10_000_000;

/// Checks `spec` and builds every point of its grid (path, type, range, the world and its
/// URDF), before anything runs.
pub fn plan_sweep(spec: &SweepSpec) -> Result<SweepPlan, ExperimentError> {
    if !(1..=MAX_SEEDS).contains(&spec.seeds) {
        return Err(ExperimentError::param(
            "--seeds",
            spec.seeds,
            "in [1, 1000000]",
        ));
    }
    if let Some(d) = spec.duration
        && !(d > 0.0 && d <= fulcrum_sim::scene::MAX_DURATION)
    {
        return Err(ExperimentError::param(
            "--duration",
            fulcrum_sim::scene::number_text(d),
            "in (0, 1e7] s",
        ));
    }
    let mut names = BTreeSet::new();
    for p in &spec.set {
        if p.values.is_empty() {
            return Err(ExperimentError::param(&p.path, "[]", "at least one value"));
        }
        if !names.insert(&p.path) {
            return Err(ExperimentError::param("--set", &p.path, "each path once"));
        }
    }
    let base = Scene::load(&spec.scene).map_err(|e| ExperimentError::Scene(e.into()))?;
    let name = base.name_or(&spec.scene);
    let base_value = toml::Value::try_from(&base).map_err(|e| ExperimentError::Toml {
        path: spec.scene.clone(),
        message: e.to_string(),
    })?;
    let sizes: Vec<usize> = spec.set.iter().map(|p| p.values.len()).collect();
    let count: usize = sizes.iter().product();
    // Every point is built (URDF included) before anything runs: bound the grid first.
    if count.saturating_mul(spec.seeds) > MAX_RUNS {
        return Err(ExperimentError::param(
            "--set × --seeds",
            format!("{count} points × {} seeds", spec.seeds),
            "at most 10000000 runs",
        ));
    }
    let mut points = Vec::with_capacity(count);
    for index in 0..count {
        // Mixed-radix digits, the last parameter fastest.
        let mut rest = index;
        let mut digits = vec![0; sizes.len()];
        for (d, &n) in digits.iter_mut().zip(&sizes).rev() {
            *d = rest % n;
            rest /= n;
        }
        let mut value = base_value.clone();
        let mut texts = Vec::with_capacity(sizes.len());
        for (p, &d) in spec.set.iter().zip(&digits) {
            set_path(&mut value, &p.path, &p.values[d], &spec.scene)?;
            texts.push(value_text(&p.values[d]));
        }
        let scene: Scene =
            value
                .try_into()
                .map_err(|e: toml::de::Error| ExperimentError::Toml {
                    path: spec.scene.clone(),
                    message: format!("at {}: {e}", describe(&spec.set, &texts)),
                })?;
        scene
            .validate(&spec.scene)
            .map_err(|e| ExperimentError::Scene(e.into()))?;
        // The URDF-dependent checks too (joint names, estimator labels, the hand).
        World::new(&scene, &spec.scene).map_err(ExperimentError::Scene)?;
        points.push(GridPoint {
            index,
            values: texts,
            scene,
        });
    }
    let seeds = (0..spec.seeds).map(|k| run_seed(base.seed, k, 0)).collect();
    Ok(SweepPlan {
        spec: spec.clone(),
        name,
        points,
        seeds,
    })
}

pub(crate) fn describe(set: &[SweptParameter], texts: &[String]) -> String {
    set.iter()
        .zip(texts)
        .map(|(p, v)| format!("{} = {v}", p.path))
        .collect::<Vec<_>>()
        .join(", ")
}
