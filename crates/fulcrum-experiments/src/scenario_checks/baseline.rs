//! The baseline of every checked value, and how far a value may move from it.

use super::*;

/// How far a value may move from its baseline before it is a regression.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    /// A fraction of the baseline value (`10%` → 0.1).
    Relative(f64),
    /// In the quantity's SI unit.
    Absolute(f64),
}

impl Tolerance {
    /// `10%` (relative) or `0.0001` (absolute, SI).
    pub fn parse(text: &str) -> Result<Self, ExperimentError> {
        let bad = || {
            ExperimentError::param(
                "--tolerance",
                format!("{text:?}"),
                "a percentage in [0, 1000]% (e.g. 10%) or an absolute amount ≥ 0 in the quantity's SI unit (e.g. 0.0001)",
            )
        };
        let t = text.trim();
        match t.strip_suffix('%') {
            Some(p) => {
                let v: f64 = p.trim().parse().map_err(|_| bad())?;
                if !(0.0..=1000.0).contains(&v) {
                    return Err(bad());
                }
                Ok(Self::Relative(v / 100.0))
            }
            None => {
                let v: f64 = t.parse().map_err(|_| bad())?;
                if !(v.is_finite() && (0.0..=1e9).contains(&v)) {
                    return Err(bad());
                }
                Ok(Self::Absolute(v))
            }
        }
    }

    /// The change allowed from `base`.
    pub fn allowed(self, base: f64) -> f64 {
        match self {
            Self::Relative(r) => r * base.abs(),
            Self::Absolute(a) => a,
        }
    }
}

impl std::fmt::Display for Tolerance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Relative(r) => write!(f, "{}%", r * 100.0),
            Self::Absolute(a) => write!(f, "{a}"),
        }
    }
}

/// The checked values of a previous run, by scene name and expectation name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Baseline {
    /// By (scene, expectation): the value and what it is (quantity, estimator, statistic), so
    /// a row kept from an earlier file is written back whole.
    values: BTreeMap<(String, String), Entry>,
}

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    about: [String; 3],
    value: f64,
}

/// The header of a baseline CSV.
pub const BASELINE_COLUMNS: [&str; 6] = [
    "scene",
    "expectation",
    "quantity",
    "estimator",
    "statistic",
    "value",
];

#[derive(serde::Deserialize)]
struct BaselineRow {
    scene: String,
    expectation: String,
    #[serde(default)]
    quantity: String,
    #[serde(default)]
    estimator: String,
    #[serde(default)]
    statistic: String,
    value: f64,
}

impl Baseline {
    /// The values of `results` (every check with a value).
    pub fn of(results: &[SceneResult]) -> Self {
        let mut values = BTreeMap::new();
        for r in results {
            for c in r.checks() {
                if let Some(value) = c.value {
                    let e = &c.expectation;
                    let about = [
                        c.quantity.name().to_string(),
                        e.estimator.clone().unwrap_or_else(|| "-".into()),
                        e.statistic.name().to_string(),
                    ];
                    values.insert((r.name.clone(), c.id.clone()), Entry { about, value });
                }
            }
        }
        Self { values }
    }

    /// The baseline value of expectation `id` of scene `scene`.
    pub fn get(&self, scene: &str, id: &str) -> Option<f64> {
        self.values
            .get(&(scene.to_owned(), id.to_owned()))
            .map(|e| e.value)
    }

    /// How many values it holds.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Does it hold none?
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Writes `path` (atomically): one row per value, numbers as shortest round-trip text, so
    /// reading it back gives the same bits. Rows of `keep` (a previous baseline) for scenes not
    /// in this run stay (a sharded run adds to a file instead of dropping the others' rows).
    pub fn save(
        path: &Path,
        results: &[SceneResult],
        keep: Option<&Baseline>,
    ) -> Result<usize, ExperimentError> {
        let run: std::collections::BTreeSet<&str> =
            results.iter().map(|r| r.name.as_str()).collect();
        let mut rows = Baseline::of(results).values;
        if let Some(k) = keep {
            for (key, entry) in &k.values {
                if !run.contains(key.0.as_str()) {
                    rows.insert(key.clone(), entry.clone());
                }
            }
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(BASELINE_COLUMNS)
            .map_err(ExperimentError::csv(path))?;
        for ((scene, id), Entry { about, value }) in &rows {
            let [q, est, stat] = about;
            w.write_record([scene, id, q, est, stat, &value.to_string()])
                .map_err(ExperimentError::csv(path))?;
        }
        let bytes = w
            .into_inner()
            .map_err(|e| ExperimentError::io(path)(e.into_error()))?;
        crate::writers::write_atomically(path, &bytes)?;
        Ok(rows.len())
    }

    /// Reads a baseline CSV; an error names the file and the line.
    pub fn load(path: &Path) -> Result<Self, ExperimentError> {
        let meta = std::fs::metadata(path).map_err(ExperimentError::io(path))?;
        if meta.len() > MAX_BASELINE_BYTES {
            return Err(ExperimentError::param(
                &path.display().to_string(),
                format!("{} bytes", meta.len()),
                "a baseline of at most 64 MiB",
            ));
        }
        let bytes = ExperimentError::read_table(path)?;
        let mut reader = csv::Reader::from_reader(&bytes[..]);
        let header = crate::writers::csv_header(&mut reader, path)?;
        for c in ["scene", "expectation", "value"] {
            crate::scene_sweep::column(path, &header, c)?;
        }
        let mut values = BTreeMap::new();
        for (k, row) in reader.deserialize::<BaselineRow>().enumerate() {
            let line = k as u64 + 2;
            let row = row.map_err(ExperimentError::csv(path))?;
            if !row.value.is_finite() {
                return Err(ExperimentError::NotANumber {
                    path: path.to_owned(),
                    line,
                    column: "value".into(),
                    value: row.value.to_string(),
                });
            }
            let entry = Entry {
                about: [row.quantity, row.estimator, row.statistic],
                value: row.value,
            };
            if values
                .insert((row.scene.clone(), row.expectation.clone()), entry)
                .is_some()
            {
                return Err(ExperimentError::param(
                    &format!("{}:{line}", path.display()),
                    format!("{} / {}", row.scene, row.expectation),
                    "one row per scene and expectation (this one is there twice)",
                ));
            }
        }
        Ok(Self { values })
    }
}

/// A checked value against its baseline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Comparison {
    /// No baseline value for it.
    New,
    /// Within the tolerance of the baseline value.
    Within {
        /// The baseline value.
        base: f64,
    },
    /// Better than the baseline by more than the tolerance (re-save the baseline to keep it).
    Improved {
        /// The baseline value.
        base: f64,
    },
    /// Worse than the baseline by more than the tolerance: a failure.
    Regressed {
        /// The baseline value.
        base: f64,
        /// The change allowed.
        allowed: f64,
    },
}

/// `check`'s value against `base`: which way is worse follows its bound (`below`: higher is
/// worse, `above`: lower is), or, with both or none, its quantity (errors, forces and
/// penetrations: higher; the slide distance: lower).
pub fn compare(check: &Check, base: Option<f64>, tolerance: Tolerance) -> Option<Comparison> {
    let v = check.value?;
    let Some(base) = base else {
        return Some(Comparison::New);
    };
    let e = &check.expectation;
    let lower_is_better = match (e.below, e.above) {
        (Some(_), None) => true,
        (None, Some(_)) => false,
        _ => check.quantity.lower_is_better(),
    };
    let allowed = tolerance.allowed(base);
    let worse_by = if lower_is_better { v - base } else { base - v };
    Some(if worse_by > allowed {
        Comparison::Regressed { base, allowed }
    } else if -worse_by > allowed {
        Comparison::Improved { base }
    } else {
        Comparison::Within { base }
    })
}
