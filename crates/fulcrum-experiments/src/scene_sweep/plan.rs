//! The grid: every point built and checked (path, type, range, the world) before anything runs.

use super::*;
use crate::ExperimentError;
use crate::stats::run_seed;
use fulcrum_sim::scene::{CompiledScene, Scene};
use fulcrum_sim::world::World;
use std::collections::BTreeSet;

/// One point of the grid, ready to run.
#[derive(Debug, Clone)]
pub struct GridPoint {
    /// 0-based.
    pub index: usize,
    /// The values of the swept parameters, as text.
    pub values: Vec<String>,
    /// The scene at this point.
    pub scene: CompiledScene,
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
    /// The sweep's identity (`sweep_id` in its CSV): 16 hex digits of a SHA-256 of every
    /// point's scene and its URDF's contents, the seeds and the duration, so that `sweep-merge` and `--resume` refuse
    /// shards of another sweep (another scene, scene seed, --seeds, --duration or --set) even where
    /// header and size agree. It does not depend on the working directory or the scene's path.
    pub id: String,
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
    if let Some(d) = spec.duration {
        fulcrum_sim::scene::SimDuration::new(d)
            .map_err(|e| ExperimentError::param("--duration", e.value, e.requirement))?;
    }
    check_set(spec)?;
    let base = Scene::load(&spec.scene).map_err(|e| ExperimentError::Scene(e.into()))?;
    let name = base.name_or(&spec.scene);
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
        points.push(grid_point(&base, spec, &sizes, index)?);
    }
    let seeds: Vec<u64> = (0..spec.seeds).map(|k| run_seed(base.seed, k, 0)).collect();
    let id = sweep_id(&points, &seeds, spec.duration, &spec.scene)?;
    Ok(SweepPlan {
        spec: spec.clone(),
        name,
        points,
        seeds,
        id,
    })
}

/// The checks of the swept parameters: each with values, given once, not inside another swept
/// path, its values distinct.
fn check_set(spec: &SweepSpec) -> Result<(), ExperimentError> {
    let mut names = BTreeSet::new();
    for p in &spec.set {
        if p.values.is_empty() {
            return Err(ExperimentError::param(&p.path, "[]", "at least one value"));
        }
        let flag = p.origin();
        if !names.insert(&p.path) {
            let first = spec
                .set
                .iter()
                .find(|q| q.path == p.path)
                .map_or(flag, SweptParameter::origin);
            return Err(ExperimentError::param(
                flag,
                &p.path,
                &format!("each path once (it is given by {first} too)"),
            ));
        }
        // A path inside another swept path (`body_wall.lateral.stiffness` and `body_wall`): one
        // would silently replace the other.
        if let Some(outer) = spec
            .set
            .iter()
            .find(|q| q.path != p.path && p.path.starts_with(&format!("{}.", q.path)))
        {
            return Err(ExperimentError::param(
                flag,
                &p.path,
                &format!(
                    "a path not inside another swept path ({} is swept too: its values would replace this one's)",
                    outer.path
                ),
            ));
        }
        distinct_values(p, flag)?;
    }
    Ok(())
}

/// A value given twice would make two points of one: their runs pooled as extra seeds.
/// Numbers compare as numbers (200, 200.0 and 2e2 are one value).
fn distinct_values(p: &SweptParameter, flag: &str) -> Result<(), ExperimentError> {
    let mut seen = BTreeSet::new();
    for (k, v) in p.values.iter().enumerate() {
        let key = match v {
            toml::Value::Integer(i) => format!("{:e}", *i as f64),
            toml::Value::Float(f) => format!("{f:e}"),
            other => other.to_string(),
        };
        if !seen.insert(key) {
            return Err(ExperimentError::param(
                flag,
                format!("{}={}", p.path, p.label(k)),
                "distinct values (this one is given twice)",
            ));
        }
    }
    Ok(())
}

/// Point `index` of the grid (`sizes`: the values of each parameter), built and checked.
fn grid_point(
    base: &CompiledScene,
    spec: &SweepSpec,
    sizes: &[usize],
    index: usize,
) -> Result<GridPoint, ExperimentError> {
    // Mixed-radix digits, the last parameter fastest.
    let mut rest = index;
    let mut digits = vec![0; sizes.len()];
    for (d, &n) in digits.iter_mut().zip(sizes).rev() {
        *d = rest % n;
        rest /= n;
    }
    let mut texts = Vec::with_capacity(sizes.len());
    let mut values = Vec::with_capacity(sizes.len());
    for (p, &d) in spec.set.iter().zip(&digits) {
        values.push((p.path.as_str(), &p.values[d]));
        texts.push(p.label(d));
    }
    // A sweep reports every point's numbers; the scene's [[expect]] tables were written for
    // its own run (and may name an estimator a point relabels, `dong20` → `dong50`).
    let scene = base
        .with_values(&values, &spec.scene)
        .map_err(|e| ExperimentError::Scene(e.into()))?
        .without_expectations();
    // The URDF-dependent checks too (joint names, estimator labels, the hand).
    World::new(&scene).map_err(ExperimentError::Scene)?;
    Ok(GridPoint {
        index,
        values: texts,
        scene,
    })
}

/// See [`SweepPlan::id`].
fn sweep_id(
    points: &[GridPoint],
    seeds: &[u64],
    duration: Option<f64>,
    file: &std::path::Path,
) -> Result<String, ExperimentError> {
    let mut hash = crate::fingerprint::Fingerprint::default();
    // Each URDF's contents, not its path, read once per file.
    let mut urdfs: std::collections::BTreeMap<std::path::PathBuf, String> = Default::default();
    for p in points {
        // The scene as the run uses it (the seed, a u64 TOML cannot hold, is in `seeds`).
        let scene = Scene {
            seed: 0,
            ..p.scene.scene().clone()
        };
        let text = toml::to_string(&scene).map_err(|e| {
            ExperimentError::Scene(
                fulcrum_sim::scene::SceneError::Parse {
                    path: file.to_owned(),
                    message: e.to_string(),
                }
                .into(),
            )
        })?;
        hash.piece(text.as_bytes());
        let urdf = p.scene.urdf_path(file);
        if !urdfs.contains_key(&urdf) {
            let contents = ExperimentError::read_text(&urdf)?;
            urdfs.insert(urdf.clone(), contents);
        }
        hash.piece(urdfs[&urdf].as_bytes());
        for v in &p.values {
            hash.piece(v.as_bytes());
        }
    }
    for s in seeds {
        hash.piece(&s.to_le_bytes());
    }
    hash.piece(&duration.map_or(u64::MAX, f64::to_bits).to_le_bytes());
    Ok(hash.hex())
}
