//! `fulcrum sweep`: one scene over a grid of parameters × seeds, headless and in parallel, into
//! one tidy CSV; `--shard K/N` runs a disjoint part of the same sweep on another machine and
//! [`merge_shards`] joins the parts into the file one machine would have written.
//!
//! A parameter is a dotted path into the scene as written in TOML (`body_wall.lateral.stiffness`,
//! `sensors.wrist_noise_std_deg`, `estimators.dong.0.buffer_len`, `virtual_wall.tip`). Every
//! point of the grid is built — path, type, range, and the world with its URDF — before anything
//! runs, so a typo fails in milliseconds with the path and the value in the message.
//!
//! Runs are numbered `point · seeds + seed_index`. Seed `k` is the same for every point (paired
//! comparisons: the same sensor noise at every setting), derived from the scene's seed. Finished
//! runs are appended to `<name>.partial.csv` as they end; at the end the rows are sorted by run
//! and written to `<name>.csv` (or `<name>-shard-K-of-N.csv`). `resume` keeps the finished runs
//! of an interrupted sweep and runs only the rest.

use crate::ExperimentError;
use crate::kinematic::run_seed;
use crate::plot::plot_lines;
use crate::scene_run::{RunOptions, RunSummary, run_scene_value};
use crate::stats::Spread;
use fulcrum_sim::scene::Scene;
use fulcrum_sim::world::World;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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
        let Some((path, values)) = arg.split_once('=') else {
            return Err(ExperimentError::param(
                "--set",
                arg,
                "PATH=VALUE[,VALUE…], e.g. body_wall.lateral.stiffness=500,1000",
            ));
        };
        let path = path.trim();
        if path.is_empty() || values.trim().is_empty() {
            return Err(ExperimentError::param(
                "--set",
                arg,
                "a path and at least one value",
            ));
        }
        let values = values.split(',').map(|v| parse_value(v.trim())).collect();
        Ok(Self {
            path: path.to_owned(),
            values,
        })
    }
}

fn parse_value(text: &str) -> toml::Value {
    if let Ok(i) = text.parse::<i64>() {
        return toml::Value::Integer(i);
    }
    if let Ok(f) = text.parse::<f64>() {
        return toml::Value::Float(f);
    }
    match text {
        "true" => return toml::Value::Boolean(true),
        "false" => return toml::Value::Boolean(false),
        _ => {}
    }
    let unquoted = text
        .strip_prefix('"')
        .and_then(|t| t.strip_suffix('"'))
        .unwrap_or(text);
    toml::Value::String(unquoted.to_owned())
}

/// Text of a value as written in the CSV (numbers in their shortest exact form).
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => ryu::Buffer::new().format(*f).to_owned(),
        other => other.to_string(),
    }
}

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

fn one() -> usize {
    1
}

/// A `[sweep]` file: `scene`, `seeds`, `duration`, and a `[sweep.set]` table of
/// `"dotted.path" = [values]` (applied in the table's order, alphabetical).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    sweep: SweepFileTable,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFileTable {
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

/// Which part of a sweep this machine runs: the runs `r` with `r mod count == index − 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// Parses `K/N` (1 ≤ K ≤ N).
    pub fn parse(text: &str) -> Result<Self, ExperimentError> {
        let bad = || ExperimentError::param("--shard", text, "K/N with 1 ≤ K ≤ N, e.g. 2/8");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    fn owns(&self, run: usize) -> bool {
        run % self.count == self.index - 1
    }
}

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

fn set_path(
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

/// Checks `spec` and builds every point of its grid (path, type, range, the world and its
/// URDF), before anything runs.
pub fn plan_sweep(spec: &SweepSpec) -> Result<SweepPlan, ExperimentError> {
    if spec.seeds == 0 {
        return Err(ExperimentError::param("--seeds", 0, "≥ 1"));
    }
    if let Some(d) = spec.duration
        && !(d > 0.0 && d.is_finite())
    {
        return Err(ExperimentError::param("--duration", d, "> 0 s"));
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

fn describe(set: &[SweptParameter], texts: &[String]) -> String {
    set.iter()
        .zip(texts)
        .map(|(p, v)| format!("{} = {v}", p.path))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The CSV header of a sweep.
pub fn header(plan: &SweepPlan) -> Vec<String> {
    let mut h = vec!["run".to_string()];
    h.extend(plan.spec.set.iter().map(|p| p.path.clone()));
    h.extend(
        [
            "seed_index",
            "seed",
            "quantity",
            "estimator",
            "mean",
            "rms",
            "max",
            "samples",
        ]
        .map(String::from),
    );
    h
}

/// The CSV lines of one finished run.
fn run_lines(plan: &SweepPlan, run: usize, summary: &RunSummary) -> Vec<csv::StringRecord> {
    let seeds = plan.seeds.len();
    let (point, k) = (&plan.points[run / seeds], run % seeds);
    let mut b = ryu::Buffer::new();
    let mut num = |v: f64| -> String {
        if v.is_finite() {
            b.format_finite(v).to_owned()
        } else {
            String::new()
        }
    };
    let prefix = |rec: &mut csv::StringRecord| {
        rec.push_field(&run.to_string());
        point.values.iter().for_each(|v| rec.push_field(v));
        rec.push_field(&k.to_string());
        rec.push_field(&plan.seeds[k].to_string());
    };
    let mut lines = Vec::new();
    for r in &summary.rows {
        let mut rec = csv::StringRecord::new();
        prefix(&mut rec);
        for f in [
            r.quantity.clone(),
            r.estimator.clone(),
            num(r.mean),
            num(r.rms),
            num(r.max),
        ] {
            rec.push_field(&f);
        }
        rec.push_field(&r.samples.to_string());
        lines.push(rec);
    }
    if let Some(d) = summary.hand.as_ref().and_then(|h| h.slide_distance) {
        let mut rec = csv::StringRecord::new();
        prefix(&mut rec);
        let d = num(d);
        for f in ["stop_distance_m", "-", &d, &d, &d, "1"] {
            rec.push_field(f);
        }
        lines.push(rec);
    }
    lines
}

fn csv_bytes(records: &[csv::StringRecord]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in records {
        // Writing to memory cannot fail.
        let _ = w.write_record(r);
    }
    w.into_inner().unwrap_or_default()
}

/// Reads the rows of a sweep CSV: the header and the records, dropping a cut last line.
fn read_rows(path: &Path) -> Result<(Vec<String>, Vec<csv::StringRecord>), ExperimentError> {
    let mut text = std::fs::read_to_string(path).map_err(ExperimentError::io(path))?;
    if !text.ends_with('\n') {
        // An interrupted write: the last line is incomplete.
        let keep = text.rfind('\n').map_or(0, |i| i + 1);
        text.truncate(keep);
    }
    let mut r = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let header = r
        .headers()
        .map_err(ExperimentError::csv(path))?
        .iter()
        .map(String::from)
        .collect();
    let rows = r
        .records()
        .collect::<Result<Vec<_>, _>>()
        .map_err(ExperimentError::csv(path))?;
    Ok((header, rows))
}

fn run_of(rec: &csv::StringRecord, path: &Path) -> Result<usize, ExperimentError> {
    rec.get(0)
        .and_then(|r| r.parse().ok())
        .ok_or_else(|| ExperimentError::NotANumber {
            path: path.to_owned(),
            line: rec.position().map_or(0, |p| p.line()),
            column: "run".into(),
            value: rec.get(0).unwrap_or("").into(),
        })
}

/// Sorts rows by run (stable: a run's rows keep their order) and writes them with `header`.
fn write_sorted(
    path: &Path,
    header: &[String],
    mut rows: Vec<(usize, csv::StringRecord)>,
) -> Result<(), ExperimentError> {
    rows.sort_by_key(|(run, _)| *run);
    let mut w = csv::Writer::from_path(path).map_err(ExperimentError::csv(path))?;
    w.write_record(header).map_err(ExperimentError::csv(path))?;
    for (_, r) in &rows {
        w.write_record(r).map_err(ExperimentError::csv(path))?;
    }
    w.flush().map_err(ExperimentError::io(path))
}

/// A finished run: its index, its CSV lines, the simulated seconds.
type FinishedRun = (usize, Vec<csv::StringRecord>, f64);

/// A summary cell's key: point values, quantity, estimator.
type CellKey = (Vec<String>, String, String);

/// How a sweep is run.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRun {
    /// Output folder.
    pub out: PathBuf,
    /// This machine's part (all without one).
    pub shard: Option<Shard>,
    /// Keep the finished runs of an earlier, interrupted sweep into the same folder.
    pub resume: bool,
}

/// What a sweep did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOutcome {
    /// The CSV written.
    pub csv: PathBuf,
    /// Runs this machine owns.
    pub runs: usize,
    /// Of those, finished in an earlier, resumed sweep.
    pub resumed: usize,
    /// Simulated seconds run now.
    pub simulated: f64,
}

/// Runs `plan` (or this machine's shard of it) in parallel, calling `progress` after each run;
/// `stop` is polled between runs (an interrupt: finished runs stay in the partial file).
pub fn run_scene_sweep(
    plan: &SweepPlan,
    how: &SweepRun,
    progress: impl Fn() + Sync,
    stop: impl Fn() -> bool + Sync,
) -> Result<SweepOutcome, ExperimentError> {
    std::fs::create_dir_all(&how.out).map_err(ExperimentError::io(&how.out))?;
    let name = match how.shard {
        Some(s) => format!("{}-shard-{}-of-{}", plan.name, s.index, s.count),
        None => plan.name.clone(),
    };
    let final_path = how.out.join(format!("{name}.csv"));
    let partial_path = how.out.join(format!("{name}.partial.csv"));
    let header = header(plan);
    let mut kept: Vec<(usize, csv::StringRecord)> = Vec::new();
    if how.resume {
        for p in [&final_path, &partial_path] {
            if !p.exists() {
                continue;
            }
            let (h, rows) = read_rows(p)?;
            if h != header {
                return Err(ExperimentError::param(
                    &format!("--resume: {}", p.display()),
                    h.join(","),
                    "the header of this sweep (same scene and --set paths)",
                ));
            }
            // A run already kept from the finished file is not taken twice from the partial one.
            let before: BTreeSet<usize> = kept.iter().map(|(r, _)| *r).collect();
            for r in rows {
                let run = run_of(&r, p)?;
                if !before.contains(&run) {
                    kept.push((run, r));
                }
            }
        }
        // Runs are appended whole, so only the partial file's last run can have been cut off
        // mid-write: drop it whole, it reruns (one run, whatever the sweep's size).
        if partial_path.exists()
            && let Some(&(last, _)) = kept.last()
        {
            kept.retain(|(r, _)| *r != last);
        }
    }
    let done: BTreeSet<usize> = kept.iter().map(|(r, _)| *r).collect();
    let owned = plan.runs_of(how.shard);
    let todo: Vec<usize> = owned
        .iter()
        .copied()
        .filter(|r| !done.contains(r))
        .collect();
    // The partial file starts with what was kept, then grows run by run.
    {
        let mut f =
            std::fs::File::create(&partial_path).map_err(ExperimentError::io(&partial_path))?;
        let mut all = vec![csv::StringRecord::from(header.clone())];
        all.extend(kept.iter().map(|(_, r)| r.clone()));
        f.write_all(&csv_bytes(&all))
            .map_err(ExperimentError::io(&partial_path))?;
    }
    let sink = Mutex::new(
        std::fs::OpenOptions::new()
            .append(true)
            .open(&partial_path)
            .map_err(ExperimentError::io(&partial_path))?,
    );
    let options = RunOptions {
        duration: plan.spec.duration,
        realtime: false,
    };
    let seeds = plan.seeds.len();
    let results: Vec<Result<Option<FinishedRun>, ExperimentError>> = todo
        .par_iter()
        .map(|&run| {
            if stop() {
                return Ok(None);
            }
            let mut scene = plan.points[run / seeds].scene.clone();
            scene.seed = plan.seeds[run % seeds];
            let summary = run_scene_value(scene, &plan.spec.scene, &options, None, |_, _| true)?;
            let lines = run_lines(plan, run, &summary);
            {
                let mut f = sink.lock().unwrap_or_else(|p| p.into_inner());
                f.write_all(&csv_bytes(&lines))
                    .and_then(|_| f.flush())
                    .map_err(ExperimentError::io(&partial_path))?;
            }
            progress();
            Ok(Some((run, lines, summary.simulated)))
        })
        .collect();
    let mut simulated = 0.0;
    let mut rows = kept;
    let mut finished = done.len();
    for r in results {
        if let Some((run, lines, sim)) = r? {
            simulated += sim;
            finished += 1;
            rows.extend(lines.into_iter().map(|l| (run, l)));
        }
    }
    if finished < owned.len() {
        // Interrupted: the partial file holds every finished run; `--resume` continues.
        return Ok(SweepOutcome {
            csv: partial_path,
            runs: owned.len(),
            resumed: done.len(),
            simulated,
        });
    }
    write_sorted(&final_path, &header, rows)?;
    std::fs::remove_file(&partial_path).map_err(ExperimentError::io(&partial_path))?;
    Ok(SweepOutcome {
        csv: final_path,
        runs: owned.len(),
        resumed: done.len(),
        simulated,
    })
}

/// Joins the CSVs of a sweep's shards into `output`: the file one machine would have written
/// (rows sorted by run). Refuses different headers, a run in two shards, and missing runs.
pub fn merge_shards(inputs: &[PathBuf], output: &Path) -> Result<usize, ExperimentError> {
    let mut header: Option<Vec<String>> = None;
    let mut rows: Vec<(usize, csv::StringRecord)> = Vec::new();
    let mut owner: BTreeMap<usize, &Path> = BTreeMap::new();
    for p in inputs {
        let (h, recs) = read_rows(p)?;
        match &header {
            None => header = Some(h),
            Some(first) if *first != h => {
                return Err(ExperimentError::param(
                    &p.display().to_string(),
                    h.join(","),
                    "the same header as the other shards (the same sweep)",
                ));
            }
            Some(_) => {}
        }
        let mut mine = BTreeSet::new();
        for r in recs {
            let run = run_of(&r, p)?;
            if mine.insert(run)
                && let Some(other) = owner.insert(run, p)
            {
                return Err(ExperimentError::param(
                    &p.display().to_string(),
                    format!("run {run}"),
                    &format!("in one shard only (also in {})", other.display()),
                ));
            }
            rows.push((run, r));
        }
    }
    let Some(header) = header else {
        return Err(ExperimentError::param(
            "sweep-merge",
            "no inputs",
            "at least one CSV",
        ));
    };
    if let Some(&last) = owner.keys().next_back()
        && let Some(missing) = (0..=last).find(|r| !owner.contains_key(r))
    {
        return Err(ExperimentError::param(
            "sweep-merge",
            format!("run {missing} missing"),
            "every run of the sweep (a shard is missing or unfinished)",
        ));
    }
    let runs = owner.len();
    write_sorted(output, &header, rows)?;
    Ok(runs)
}

/// Per point and estimator: the spread over seeds of one quantity's mean.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepCell {
    /// Values of the swept parameters.
    pub values: Vec<String>,
    /// The quantity (`fulcrum_error_m`, …).
    pub quantity: String,
    /// The estimator (`-` for the world's quantities).
    pub estimator: String,
    /// Over seeds.
    pub spread: Spread,
}

/// Summarises a sweep CSV (one machine's, or merged): per point, quantity and estimator, the
/// mean and spread over seeds. Returns the parameter names too.
pub fn summarise_sweep(path: &Path) -> Result<(Vec<String>, Vec<SweepCell>), ExperimentError> {
    let (header, rows) = read_rows(path)?;
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| ExperimentError::MissingColumn {
                path: path.to_owned(),
                column: name.into(),
                header: header.join(","),
            })
    };
    let (seed_col, q_col, e_col, m_col) = (
        col("seed_index")?,
        col("quantity")?,
        col("estimator")?,
        col("mean")?,
    );
    let params: Vec<String> = header[1..seed_col].to_vec();
    // (point values, quantity, estimator) → (first row, means over seeds).
    let mut cells: BTreeMap<CellKey, (usize, Vec<f64>)> = BTreeMap::new();
    for (order, r) in rows.iter().enumerate() {
        let values: Vec<String> = (1..seed_col)
            .map(|c| r.get(c).unwrap_or("").into())
            .collect();
        let key = (
            values,
            r.get(q_col).unwrap_or("").into(),
            r.get(e_col).unwrap_or("").into(),
        );
        let mean = r
            .get(m_col)
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN);
        cells.entry(key).or_insert((order, Vec::new())).1.push(mean);
    }
    let mut out: Vec<(usize, SweepCell)> = cells
        .into_iter()
        .map(|((values, quantity, estimator), (order, v))| {
            (
                order,
                SweepCell {
                    values,
                    quantity,
                    estimator,
                    spread: Spread::of(v),
                },
            )
        })
        .collect();
    // First-appearance order: points in run order, quantities as the runs list them.
    out.sort_by_key(|(o, _)| *o);
    Ok((params, out.into_iter().map(|(_, c)| c).collect()))
}

/// One PNG per numeric swept parameter and main quantity (fulcrum error, tip error, wall
/// penetration, stop distance): the mean over seeds and the other parameters, one line per
/// estimator. Returns the files written.
pub fn plot_sweep_cells(
    dir: &Path,
    name: &str,
    params: &[String],
    cells: &[SweepCell],
) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut written = Vec::new();
    for (k, param) in params.iter().enumerate() {
        let numeric = cells.iter().all(|c| c.values[k].parse::<f64>().is_ok());
        if !numeric {
            continue;
        }
        for quantity in [
            "fulcrum_error_m",
            "tip_error_m",
            "wall_penetration_true_m",
            "stop_distance_m",
        ] {
            let mut by_label: BTreeMap<&str, BTreeMap<u64, (f64, f64, usize)>> = BTreeMap::new();
            for c in cells.iter().filter(|c| c.quantity == quantity) {
                let x: f64 = c.values[k].parse().unwrap_or(f64::NAN);
                let e = by_label
                    .entry(c.estimator.as_str())
                    .or_default()
                    .entry(x.to_bits())
                    .or_insert((x, 0.0, 0));
                e.1 += c.spread.mean;
                e.2 += 1;
            }
            if by_label.is_empty() {
                continue;
            }
            let curves: Vec<(&str, Vec<(f64, f64)>)> = by_label
                .into_iter()
                .map(|(l, pts)| {
                    let mut v: Vec<(f64, f64)> = pts
                        .into_values()
                        .map(|(x, s, n)| (x, s / n as f64))
                        .collect();
                    v.sort_by(|a, b| a.0.total_cmp(&b.0));
                    (l, v)
                })
                .collect();
            let file = dir.join(format!(
                "{name}-{}-{}.png",
                param.replace('.', "_"),
                quantity.trim_end_matches("_m")
            ));
            plot_lines(
                &file,
                &format!(
                    "{name}: {} against {param}",
                    quantity.trim_end_matches("_m")
                ),
                param,
                &format!("{} [mm]", quantity.trim_end_matches("_m").replace('_', " ")),
                1.0,
                &curves,
            )?;
            written.push(file);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_arguments_parse_to_typed_values() {
        let p = SweptParameter::parse("a.b=1, 2.5,true,ekf+refined,\"x y\"").expect("parses");
        assert_eq!(p.path, "a.b");
        assert_eq!(
            p.values,
            vec![
                toml::Value::Integer(1),
                toml::Value::Float(2.5),
                toml::Value::Boolean(true),
                toml::Value::String("ekf+refined".into()),
                toml::Value::String("x y".into()),
            ]
        );
        assert!(SweptParameter::parse("no-equals").is_err());
        assert!(SweptParameter::parse("a=").is_err());
    }

    #[test]
    fn paths_reach_tables_and_arrays_and_integers_widen_to_floats() {
        let mut v: toml::Value =
            toml::from_str("x = 1.5\n[t]\nlist = [{ n = 3 }]\nname = \"a\"").expect("toml");
        let scene = Path::new("s.toml");
        set_path(&mut v, "x", &toml::Value::Integer(2), scene).expect("int to float");
        assert_eq!(v["x"], toml::Value::Float(2.0));
        set_path(&mut v, "t.list.0.n", &toml::Value::Integer(7), scene).expect("array");
        assert_eq!(v["t"]["list"][0]["n"], toml::Value::Integer(7));
        let e = set_path(&mut v, "t.list.1.n", &toml::Value::Integer(7), scene).expect_err("index");
        assert!(e.to_string().contains("t.list.1"), "{e}");
        let e = set_path(&mut v, "t.list.0.n", &toml::Value::Float(7.5), scene).expect_err("type");
        assert!(e.to_string().contains("an integer"), "{e}");
        let e = set_path(&mut v, "t", &toml::Value::Integer(1), scene).expect_err("table");
        assert!(e.to_string().contains("tables and arrays"), "{e}");
    }

    #[test]
    fn shards_partition_the_runs() {
        let shards: Vec<Shard> = (1..=4).map(|index| Shard { index, count: 4 }).collect();
        for run in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.owns(run)).count(), 1);
        }
    }
}
