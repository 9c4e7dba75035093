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
    /// How each value is written in the CSV's column (default: the value as TOML text; the file
    /// stem for `--set-file`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<Vec<String>>,
    /// Where the user gave it, as errors name it (`--set`, `--set-file`, `sweep.toml [sweep.set]`);
    /// empty: by the flag its values suggest.
    #[serde(skip)]
    pub given_by: String,
}

/// The most files one `--set-file` takes.
pub const MAX_SET_FILES: usize = 1000;

impl SweptParameter {
    /// Parses `path=file1.toml,file2.toml,…`: each value is a whole table read from a file (e.g.
    /// `body_wall=walls/soft.toml,walls/stiff.toml`), labelled by its file stem in the CSV. A
    /// table wall's relative `lateral.file` is taken relative to the wall file.
    pub fn parse_files(arg: &str) -> Result<Self, ExperimentError> {
        let bad = |what: &str| ExperimentError::param("--set-file", arg, what);
        let (path, files) = arg
            .split_once('=')
            .ok_or_else(|| bad("PATH=FILE1.toml,FILE2.toml,…"))?;
        let path = path.trim();
        if path.is_empty() {
            return Err(bad("a dotted path before `=`"));
        }
        let files: Vec<&str> = files.split(',').map(str::trim).collect();
        if files.iter().any(|f| f.is_empty()) || files.len() > MAX_SET_FILES {
            return Err(bad("1 to 1000 comma-separated file names"));
        }
        let mut values = Vec::with_capacity(files.len());
        let mut labels = Vec::with_capacity(files.len());
        for f in &files {
            let file = Path::new(f);
            let text = ExperimentError::read_text(file)?;
            let mut table: toml::Table =
                text.parse()
                    .map_err(|e: toml::de::Error| ExperimentError::Toml {
                        path: file.to_owned(),
                        message: e.to_string(),
                    })?;
            // A file written as a scene section (`[body_wall]` and its lines, as fit-wall.toml
            // gives them) is that section.
            let last = path.rsplit('.').next().unwrap_or(path);
            if table.len() == 1
                && let Some(toml::Value::Table(inner)) = table.get(last)
            {
                table = inner.clone();
            }
            if let Some(toml::Value::Table(lateral)) = table.get_mut("lateral")
                && let Some(toml::Value::String(csv)) = lateral.get_mut("file")
                && Path::new(csv.as_str()).is_relative()
            {
                let dir = file.parent().unwrap_or_else(|| Path::new("."));
                let absolute =
                    std::path::absolute(dir.join(&*csv)).map_err(ExperimentError::io(file))?;
                *csv = absolute.display().to_string();
            }
            values.push(toml::Value::Table(table));
            let stem = file
                .file_stem()
                .map_or_else(|| f.to_string(), |s| s.to_string_lossy().into_owned());
            labels.push(stem);
        }
        // Labels name the runs' values: two files of one stem are named by their paths.
        let unique: std::collections::BTreeSet<&String> = labels.iter().collect();
        if unique.len() != labels.len() {
            labels = files.iter().map(|f| f.to_string()).collect();
        }
        Ok(Self {
            path: path.to_string(),
            values,
            labels: Some(labels),
            given_by: "--set-file".into(),
        })
    }

    /// The CSV text of value `k`.
    pub fn label(&self, k: usize) -> String {
        match &self.labels {
            Some(l) => l.get(k).cloned().unwrap_or_default(),
            None => value_text(&self.values[k]),
        }
    }

    /// Parses `path=v1,v2,…` (each value a TOML number, boolean, or a bare or quoted string).
    pub fn parse(arg: &str) -> Result<Self, ExperimentError> {
        let (path, values) = fulcrum_sim::overrides::parse_assignment(arg)
            .map_err(|e| ExperimentError::param(&e.field, e.value, &e.requirement))?;
        Ok(Self {
            path,
            values,
            labels: None,
            given_by: "--set".into(),
        })
    }

    /// Where the user gave it (see [`SweptParameter::given_by`]).
    pub fn origin(&self) -> &str {
        match (self.given_by.as_str(), &self.labels) {
            ("", Some(_)) => "--set-file",
            ("", None) => "--set",
            (given, _) => given,
        }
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
        let text = ExperimentError::read_text(path)?;
        use fulcrum_sim::range::TomlError;
        let file: SweepFile =
            fulcrum_sim::range::parse_toml(&text).map_err(|e| ExperimentError::Toml {
                path: path.to_owned(),
                message: match e {
                    TomlError::Syntax(message) => message,
                    // `[sweep.set]` keys are whole paths: unquoted, TOML reads a dotted key as
                    // nested tables.
                    TomlError::Field { error, line } if error.message.contains("expected a sequence") => {
                        format!(
                            "{} (quote a dotted path: \"body_wall.lateral.stiffness\" = [500, 2000])",
                            error.text(line)
                        )
                    }
                    TomlError::Field { error, line } => error.text(line),
                },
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
                .map(|(key, values)| SweptParameter {
                    path: key,
                    values,
                    labels: None,
                    given_by: format!("{} [sweep.set]", path.display()),
                })
                .collect(),
        })
    }
}
