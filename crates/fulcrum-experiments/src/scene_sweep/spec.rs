//! The sweep as asked for: `--set path=v1,v2` parameters, seeds, the `[sweep]` file.

use crate::ExperimentError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One swept parameter: a dotted path into the scene and the values it takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweptParameter {
    /// Dotted path (`body_wall.lateral.stiffness`; array elements by index).
    pub path: String,
    /// Values, in order.
    pub values: Vec<toml::Value>,
}

impl SweptParameter {
    /// Parses `path=v1,v2,…` (each value a TOML number, boolean, or a bare or quoted string).
    pub fn parse(arg: &str) -> Result<Self, ExperimentError> {
        let (path, values) = fulcrum_sim::overrides::parse_assignment(arg)
            .map_err(|e| ExperimentError::param(&e.field, e.value, &e.requirement))?;
        Ok(Self { path, values })
    }
}

pub(crate) use fulcrum_sim::overrides::value_text;

/// A sweep: the scene, the grid, the seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The scene file.
    pub scene: PathBuf,
    /// Seeds per point of the grid (default: 1).
    #[serde(default = "one")]
    pub seeds: usize,
    /// Simulated seconds per run (default: the scene's duration).
    #[serde(default)]
    pub duration: Option<f64>,
    /// The swept parameters, in order (the grid is their product, the last varying fastest).
    #[serde(default)]
    pub set: Vec<SweptParameter>,
}

pub(crate) fn one() -> usize {
    1
}

/// A `[sweep]` file: `scene`, `seeds`, `duration`, and a `[sweep.set]` table of
/// `"dotted.path" = [values]` (applied in the table's order, alphabetical).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SweepFile {
    sweep: SweepFileTable,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SweepFileTable {
    scene: PathBuf,
    #[serde(default = "one")]
    seeds: usize,
    #[serde(default)]
    duration: Option<f64>,
    #[serde(default)]
    set: BTreeMap<String, Vec<toml::Value>>,
}

impl SweepSpec {
    /// Reads a `[sweep]` file; a relative `scene` is resolved against the file's folder.
    pub fn from_file(path: &Path) -> Result<Self, ExperimentError> {
        let text = std::fs::read_to_string(path).map_err(ExperimentError::io(path))?;
        let file: SweepFile = toml::from_str(&text).map_err(|e| ExperimentError::Toml {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let t = file.sweep;
        Ok(Self {
            scene: path
                .parent()
                .unwrap_or_else(|| Path::new("."))
                .join(t.scene),
            seeds: t.seeds,
            duration: t.duration,
            set: t
                .set
                .into_iter()
                .map(|(path, values)| SweptParameter { path, values })
                .collect(),
        })
    }
}
