//! `fulcrum test`: every scene with `[[expect]]` under some paths, run in parallel, checked, and
//! reported for CI — a JUnit XML file, a Markdown table, a baseline of every checked value.
//!
//! Scenes are found in the files given and, recursively, in the `*.toml` files of the folders
//! given that have `[[expect]]` tables (a folder's other TOML files — sweep specs, wall models —
//! are left alone; a file there that is not valid TOML is reported as an error, not skipped).

use crate::ExperimentError;
use crate::scene_run::{RunOptions, RunOutputs, RunSummary, run_scene_value};
use crate::scene_sweep::Shard;
use crate::summary::{Check, Status};
use fulcrum_sim::scene::Scene;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// The deepest folder searched below a path given.
pub const MAX_DEPTH: usize = 32;
/// The most scenes one `fulcrum test` runs.
pub const MAX_SCENES: usize = 10_000;
/// The largest baseline file read, bytes.
pub const MAX_BASELINE_BYTES: u64 = 64 << 20;

/// The scene files under `paths`: files as given (each must have expectations), folders
/// searched for `*.toml` files with `[[expect]]` (or that are not valid TOML: those fail as
/// errors). Sorted, without repeats.
pub fn find_scenes(paths: &[PathBuf]) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut found = Vec::new();
    for p in paths {
        let meta = std::fs::metadata(p).map_err(ExperimentError::io(p))?;
        if meta.is_dir() {
            walk(p, 0, &mut found)?;
        } else {
            let text = ExperimentError::read_text(p)?;
            if let Ok(table) = text.parse::<toml::Table>()
                && !table.contains_key("expect")
            {
                return Err(ExperimentError::param(
                    &p.display().to_string(),
                    "a scene without [[expect]] tables",
                    "a scene with expectations (nothing to test in it)",
                ));
            }
            found.push(p.clone());
        }
        if found.len() > MAX_SCENES {
            return Err(ExperimentError::param(
                "PATHS",
                format!("more than {MAX_SCENES} scenes"),
                "at most 10000 scenes per run",
            ));
        }
    }
    found.sort();
    found.dedup();
    Ok(found)
}

fn walk(dir: &Path, depth: usize, found: &mut Vec<PathBuf>) -> Result<(), ExperimentError> {
    if depth > MAX_DEPTH {
        return Err(ExperimentError::param(
            &dir.display().to_string(),
            format!("{depth} folders deep"),
            "at most 32 folders below a path given",
        ));
    }
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(ExperimentError::io(dir))?
        .collect::<Result<_, _>>()
        .map_err(ExperimentError::io(dir))?;
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let path = e.path();
        // Symbolic links to folders are not followed (no loops); links to files are read.
        let kind = e.file_type().map_err(ExperimentError::io(&path))?;
        if kind.is_dir() {
            walk(&path, depth + 1, found)?;
        } else if path.extension().is_some_and(|x| x == "toml") {
            let text = ExperimentError::read_text(&path)?;
            match text.parse::<toml::Table>() {
                Ok(t) if !t.contains_key("expect") => {}
                _ => found.push(path),
            }
        }
        if found.len() > MAX_SCENES {
            return Ok(());
        }
    }
    Ok(())
}

/// One scene's result.
#[derive(Debug, Clone)]
pub struct SceneResult {
    /// The file.
    pub path: PathBuf,
    /// The scene's name (the file stem if it did not load).
    pub name: String,
    /// What happened.
    pub outcome: SceneOutcome,
    /// Wall-clock time of the run, s.
    pub wall_clock: f64,
}

/// How a scene's test went.
#[derive(Debug, Clone)]
pub enum SceneOutcome {
    /// It ran; its expectations are checked.
    Ran(Box<RunSummary>),
    /// It could not run (a bad scene, a diverged simulation): the error, its chain on one line.
    Error(String),
    /// It did not run (or was cut short) because the run was interrupted.
    Interrupted,
}

impl SceneResult {
    /// The checks (none unless it ran).
    pub fn checks(&self) -> &[Check] {
        match &self.outcome {
            SceneOutcome::Ran(s) => &s.checks,
            _ => &[],
        }
    }
}

/// How `fulcrum test` runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct TestOptions {
    /// Worker threads (default: rayon's, one per core).
    pub threads: Option<usize>,
    /// Only this shard of the sorted scenes.
    pub shard: Option<Shard>,
}

/// Runs `scenes` (from [`find_scenes`]) in parallel. `on_step(steps_done_now)` is called every
/// 100 steps of any scene (a progress bar); `planned` gets the total steps first. Each scene's
/// files go to `out/<name>/` when `out` is given. With `interrupt` raised, running scenes stop
/// after their step and the rest do not start ([`SceneOutcome::Interrupted`]).
pub fn run_scene_tests(
    scenes: &[PathBuf],
    options: &TestOptions,
    out: Option<&Path>,
    interrupt: &AtomicBool,
    planned: impl FnOnce(u64),
    on_step: impl Fn(u64) + Sync,
) -> Result<Vec<SceneResult>, ExperimentError> {
    let chosen: Vec<&PathBuf> = scenes
        .iter()
        .enumerate()
        .filter(|(k, _)| options.shard.is_none_or(|s| s.owns(*k)))
        .map(|(_, p)| p)
        .collect();
    let loaded: Vec<(&PathBuf, Result<Scene, String>)> = chosen
        .iter()
        .map(|p| (*p, Scene::load(p).map_err(|e| fulcrum_sim::error_chain(&e))))
        .collect();
    // Names key the reports and the baselines: two scenes of one name would mix them up.
    let mut names: BTreeMap<String, &Path> = BTreeMap::new();
    for (p, s) in &loaded {
        let name = scene_name(p, s.as_ref().ok());
        if let Some(first) = names.insert(name.clone(), p) {
            return Err(ExperimentError::param(
                &p.display().to_string(),
                format!("name {name:?}, as {}", first.display()),
                "a name of its own: set `name = \"…\"` in one of them (reports and baselines are keyed by it)",
            ));
        }
    }
    let steps: u64 = loaded
        .iter()
        .filter_map(|(_, s)| s.as_ref().ok())
        .map(|s| (s.duration.get() / s.dt.get()).round() as u64)
        .sum();
    planned(steps);
    if let Some(o) = out {
        crate::scene_run::prepare_out_dir(o)?;
    }
    let run_one = |(path, scene): &(&PathBuf, Result<Scene, String>)| -> SceneResult {
        let name = scene_name(path, scene.as_ref().ok());
        let started = std::time::Instant::now();
        let outcome = match scene {
            Err(e) => SceneOutcome::Error(e.clone()),
            Ok(_) if interrupt.load(Ordering::SeqCst) => SceneOutcome::Interrupted,
            Ok(scene) => {
                let outputs = out.map(|o| RunOutputs {
                    dir: o.join(&name),
                    csv: true,
                    rrd: Some(fulcrum_record::RrdTarget::File(fulcrum_record::rrd_path(
                        &o.join(&name),
                        &name,
                    ))),
                    record: fulcrum_record::RecordOptions::default(),
                });
                let mut last = 0;
                let ran = run_scene_value(
                    scene.clone(),
                    path,
                    &RunOptions::default(),
                    outputs.as_ref(),
                    |done, _| {
                        if done % 100 == 0 {
                            on_step(done - last);
                            last = done;
                        }
                        !interrupt.load(Ordering::SeqCst)
                    },
                );
                match ran {
                    Ok(s) if s.cut_short => SceneOutcome::Interrupted,
                    Ok(s) => SceneOutcome::Ran(Box::new(s)),
                    Err(e) => SceneOutcome::Error(fulcrum_sim::error_chain(&e)),
                }
            }
        };
        SceneResult {
            path: (*path).clone(),
            name,
            outcome,
            wall_clock: started.elapsed().as_secs_f64(),
        }
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.unwrap_or(0))
        .build()
        .map_err(|e| ExperimentError::param("--threads", e, "a thread count the system allows"))?;
    Ok(pool.install(|| loaded.par_iter().map(run_one).collect()))
}

fn scene_name(path: &Path, scene: Option<&Scene>) -> String {
    match scene {
        Some(s) => s.name_or(path),
        None => path
            .file_stem()
            .map_or("scene".into(), |s| s.to_string_lossy().into_owned()),
    }
}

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

/// One line of a report: a scene's expectation (or the scene itself when it did not run).
#[derive(Debug, Clone)]
pub struct ReportCase<'a> {
    /// The scene.
    pub scene: &'a SceneResult,
    /// The check (`None`: the scene's run, when it failed or was interrupted).
    pub check: Option<&'a Check>,
    /// Against the baseline.
    pub comparison: Option<Comparison>,
}

/// A case's verdict in a report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Passed (and did not regress).
    Pass,
    /// An expectation failed, had no value, or regressed against the baseline.
    Fail,
    /// The scene could not run.
    Error,
    /// Not run (interrupted).
    Skipped,
}

impl ReportCase<'_> {
    /// The verdict.
    pub fn verdict(&self) -> Verdict {
        match (&self.scene.outcome, self.check) {
            (SceneOutcome::Error(_), _) => Verdict::Error,
            (SceneOutcome::Interrupted, _) => Verdict::Skipped,
            (SceneOutcome::Ran(_), Some(c)) => {
                if c.status != Status::Pass
                    || matches!(self.comparison, Some(Comparison::Regressed { .. }))
                {
                    Verdict::Fail
                } else {
                    Verdict::Pass
                }
            }
            (SceneOutcome::Ran(_), None) => Verdict::Pass,
        }
    }

    /// The case's name: the expectation's, or `run`.
    pub fn name(&self) -> &str {
        self.check.map_or("run", |c| c.id.as_str())
    }

    /// What to say about it: the value, bound and margin; the baseline; the error.
    pub fn message(&self) -> String {
        match (&self.scene.outcome, self.check) {
            (SceneOutcome::Error(e), _) => e.clone(),
            (SceneOutcome::Interrupted, _) => "not run: interrupted".into(),
            (SceneOutcome::Ran(_), None) => "ran".into(),
            (SceneOutcome::Ran(_), Some(c)) => {
                let mut s = c.message();
                match self.comparison {
                    Some(Comparison::Regressed { base, allowed }) => s.push_str(&format!(
                        "; regressed from the baseline's {} by more than the {} allowed",
                        c.show(base),
                        c.show(allowed)
                    )),
                    Some(Comparison::Improved { base }) => s.push_str(&format!(
                        "; improved on the baseline's {} (save a new baseline to keep it)",
                        c.show(base)
                    )),
                    Some(Comparison::Within { base }) => {
                        s.push_str(&format!("; baseline {}", c.show(base)))
                    }
                    Some(Comparison::New) => s.push_str("; no baseline value"),
                    None => {}
                }
                s
            }
        }
    }
}

/// Every case of `results`, in order, compared with `baseline` when given.
pub fn report_cases<'a>(
    results: &'a [SceneResult],
    baseline: Option<(&Baseline, Tolerance)>,
) -> Vec<ReportCase<'a>> {
    let mut cases = Vec::new();
    for r in results {
        match &r.outcome {
            SceneOutcome::Ran(s) => {
                for c in &s.checks {
                    cases.push(ReportCase {
                        scene: r,
                        check: Some(c),
                        comparison: baseline
                            .and_then(|(b, t)| compare(c, b.get(&r.name, &c.id), t)),
                    });
                }
            }
            _ => cases.push(ReportCase {
                scene: r,
                check: None,
                comparison: None,
            }),
        }
    }
    cases
}

/// Counts of verdicts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    /// Passed.
    pub passed: usize,
    /// Failed.
    pub failed: usize,
    /// Errors.
    pub errors: usize,
    /// Skipped.
    pub skipped: usize,
}

impl Tally {
    /// Of `cases`.
    pub fn of<'x, 'y: 'x>(cases: impl IntoIterator<Item = &'x ReportCase<'y>>) -> Self {
        let mut t = Self::default();
        for c in cases {
            match c.verdict() {
                Verdict::Pass => t.passed += 1,
                Verdict::Fail => t.failed += 1,
                Verdict::Error => t.errors += 1,
                Verdict::Skipped => t.skipped += 1,
            }
        }
        t
    }

    /// Every case.
    pub fn total(&self) -> usize {
        self.passed + self.failed + self.errors + self.skipped
    }
}

/// XML 1.0 cannot hold most control characters, escaped or not.
fn xml_text(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() && !matches!(c, '\n' | '\t') {
                '\u{FFFD}'
            } else {
                c
            }
        })
        .collect()
}

fn attributes<'a>(pairs: &'a [(&'a str, String)]) -> impl Iterator<Item = (&'a str, &'a str)> {
    pairs.iter().map(|(k, v)| (*k, v.as_str()))
}

/// The JUnit XML report: a `<testsuite>` per scene, a `<testcase>` per expectation (`run` for
/// a scene that could not run), the values in each failure's message.
pub fn junit_xml(cases: &[ReportCase<'_>], results: &[SceneResult]) -> Vec<u8> {
    use quick_xml::Writer;
    use quick_xml::events::{BytesDecl, BytesText, Event};
    let total = Tally::of(cases);
    let time: f64 = results.iter().map(|r| r.wall_clock).sum();
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    // Writing to a Vec cannot fail; an error here would be a broken invariant of quick-xml.
    let written: std::io::Result<()> = (|| {
        w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        w.create_element("testsuites")
            .with_attributes(attributes(&[
                ("name", "fulcrum test".to_string()),
                ("tests", total.total().to_string()),
                ("failures", total.failed.to_string()),
                ("errors", total.errors.to_string()),
                ("skipped", total.skipped.to_string()),
                ("time", format!("{time:.3}")),
            ]))
            .write_inner_content(|w| {
                for r in results {
                    let mine: Vec<&ReportCase<'_>> =
                        cases.iter().filter(|c| std::ptr::eq(c.scene, r)).collect();
                    let t = Tally::of(mine.iter().copied());
                    let file = r.path.display().to_string();
                    w.create_element("testsuite")
                        .with_attributes(attributes(&[
                            ("name", xml_text(&r.name)),
                            ("tests", t.total().to_string()),
                            ("failures", t.failed.to_string()),
                            ("errors", t.errors.to_string()),
                            ("skipped", t.skipped.to_string()),
                            ("time", format!("{:.3}", r.wall_clock)),
                            ("file", xml_text(&file)),
                        ]))
                        .write_inner_content(|w| {
                            for c in &mine {
                                let case =
                                    w.create_element("testcase").with_attributes(attributes(&[
                                        ("name", xml_text(c.name())),
                                        ("classname", xml_text(&r.name)),
                                        ("file", xml_text(&file)),
                                        ("time", "0".to_string()),
                                    ]));
                                let message = xml_text(&c.message());
                                match c.verdict() {
                                    Verdict::Pass => {
                                        case.write_inner_content(|w| {
                                            w.create_element("system-out")
                                                .write_text_content(BytesText::new(&message))?;
                                            Ok(())
                                        })?;
                                    }
                                    v => {
                                        let (tag, kind) = match v {
                                            Verdict::Fail => ("failure", "expectation"),
                                            Verdict::Error => ("error", "run"),
                                            _ => ("skipped", "interrupted"),
                                        };
                                        case.write_inner_content(|w| {
                                            w.create_element(tag)
                                                .with_attributes([
                                                    ("message", message.as_str()),
                                                    ("type", kind),
                                                ])
                                                .write_text_content(BytesText::new(&message))?;
                                            Ok(())
                                        })?;
                                    }
                                }
                            }
                            Ok(())
                        })?;
                }
                Ok(())
            })?;
        Ok(())
    })();
    if let Err(e) = written {
        unreachable!("writing XML into memory failed: {e}");
    }
    let mut bytes = w.into_inner();
    bytes.push(b'\n');
    bytes
}

/// The Markdown report (a CI job summary): the totals, then a table of every case.
pub fn summary_markdown(cases: &[ReportCase<'_>], results: &[SceneResult]) -> String {
    let t = Tally::of(cases);
    let scenes = results.len();
    let mut s = format!(
        "## fulcrum test: {} of {} expectations passed in {scenes} scene{}\n\n",
        t.passed,
        t.total(),
        if scenes == 1 { "" } else { "s" }
    );
    if t.failed + t.errors + t.skipped > 0 {
        s.push_str(&format!(
            "{} failed, {} errors, {} skipped.\n\n",
            t.failed, t.errors, t.skipped
        ));
    }
    let with_baseline = cases.iter().any(|c| c.comparison.is_some());
    if with_baseline {
        s.push_str("| | scene | expectation | value | bound | margin | baseline |\n");
        s.push_str("|---|---|---|---|---|---|---|\n");
    } else {
        s.push_str("| | scene | expectation | value | bound | margin |\n");
        s.push_str("|---|---|---|---|---|---|\n");
    }
    let cell = |text: &str| text.replace('|', "\\|").replace('\n', " ");
    for c in cases {
        let mark = match c.verdict() {
            Verdict::Pass => "✅",
            Verdict::Fail => "❌",
            Verdict::Error => "💥",
            Verdict::Skipped => "⏭️",
        };
        let (value, bound, margin) = match c.check {
            Some(k) => (
                k.value.map_or("no value".into(), |v| k.show(v)),
                k.bound_shown(),
                k.margin.map_or(String::new(), |m| k.show(m)),
            ),
            None => (c.message(), String::new(), String::new()),
        };
        let baseline = match (c.check, c.comparison) {
            (Some(k), Some(Comparison::Regressed { base, .. })) => {
                format!("regressed (was {})", k.show(base))
            }
            (Some(k), Some(Comparison::Improved { base })) => {
                format!("improved (was {})", k.show(base))
            }
            (Some(k), Some(Comparison::Within { base })) => k.show(base),
            (_, Some(Comparison::New)) => "new".into(),
            _ => String::new(),
        };
        s.push_str(&format!(
            "| {mark} | {} | {} | {} | {} | {} |",
            cell(&c.scene.name),
            cell(c.name()),
            cell(&value),
            cell(&bound),
            cell(&margin),
        ));
        if with_baseline {
            s.push_str(&format!(" {} |", cell(&baseline)));
        }
        s.push('\n');
    }
    s
}
