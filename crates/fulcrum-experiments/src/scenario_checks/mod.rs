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
use fulcrum_sim::scene::{CompiledScene, Scene};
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
    let loaded: Vec<(&PathBuf, Result<CompiledScene, String>)> = chosen
        .iter()
        .map(|p| (*p, Scene::load(p).map_err(|e| fulcrum_sim::error_chain(&e))))
        .collect();
    // No report may replace a file a scene reads (its URDF, a recording, a curve, a mesh).
    crate::writers::guard_inputs(
        loaded
            .iter()
            .filter_map(|(_, s)| s.as_ref().ok())
            .flat_map(|s| s.inputs())
            .map(|p| p.as_path()),
    );
    unique_names(&loaded)?;
    let steps: u64 = loaded
        .iter()
        .filter_map(|(_, s)| s.as_ref().ok())
        .map(|s| fulcrum_sim::run::steps_in(s.duration.get(), s.dt.get()))
        .sum();
    planned(steps);
    if let Some(o) = out {
        crate::scene_run::prepare_out_dir(o)?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.unwrap_or(0))
        .build()
        .map_err(|e| ExperimentError::param("--threads", e, "a thread count the system allows"))?;
    Ok(pool.install(|| {
        loaded
            .par_iter()
            .map(|(path, scene)| test_scene(path, scene, out, interrupt, &on_step))
            .collect()
    }))
}

/// Names key the reports and the baselines: two scenes of one name would mix them up.
fn unique_names(
    loaded: &[(&PathBuf, Result<CompiledScene, String>)],
) -> Result<(), ExperimentError> {
    let mut names: BTreeMap<String, &Path> = BTreeMap::new();
    for (p, s) in loaded {
        let name = scene_name(p, s.as_ref().ok());
        if let Some(first) = names.insert(name.clone(), p) {
            return Err(ExperimentError::param(
                &p.display().to_string(),
                format!("name {name:?}, as {}", first.display()),
                "a name of its own: set `name = \"…\"` in one of them (reports and baselines are keyed by it)",
            ));
        }
    }
    Ok(())
}

/// One scene's test: its run (unless it did not load, or `interrupt` is raised), its files in
/// `out/<name>/` when `out` is given.
fn test_scene(
    path: &Path,
    scene: &Result<CompiledScene, String>,
    out: Option<&Path>,
    interrupt: &AtomicBool,
    on_step: &(impl Fn(u64) + Sync),
) -> SceneResult {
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
        path: path.to_path_buf(),
        name,
        outcome,
        wall_clock: started.elapsed().as_secs_f64(),
    }
}

fn scene_name(path: &Path, scene: Option<&CompiledScene>) -> String {
    match scene {
        Some(s) => s.name_or(path),
        None => path
            .file_stem()
            .map_or("scene".into(), |s| s.to_string_lossy().into_owned()),
    }
}

mod baseline;
mod junit;
mod merge;
mod report;

pub use baseline::{BASELINE_COLUMNS, Baseline, Comparison, Tolerance, compare};
pub use junit::{JunitShard, junit_xml, scenes_id};
pub use merge::{MergedJunit, merge_junit};
pub use report::{
    ReportCase, Tally, Verdict, baseline_lines, report_cases, scene_heading, summary_markdown,
};
