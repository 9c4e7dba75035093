//! Running the grid in parallel: the tidy CSV, the partial file and `--resume`.

use super::*;
use crate::ExperimentError;
use crate::scene_run::{RunOptions, RunSummary, run_scene_value};
use rayon::prelude::*;
use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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
pub(crate) fn run_lines(
    plan: &SweepPlan,
    run: usize,
    summary: &RunSummary,
) -> Vec<csv::StringRecord> {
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

pub(crate) fn csv_bytes(records: &[csv::StringRecord]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in records {
        // Writing to memory cannot fail.
        let _ = w.write_record(r);
    }
    w.into_inner().unwrap_or_default()
}

/// Reads the rows of a sweep CSV: the header and the records, dropping a cut last line.
pub(crate) fn read_rows(
    path: &Path,
) -> Result<(Vec<String>, Vec<csv::StringRecord>), ExperimentError> {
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

pub(crate) fn run_of(rec: &csv::StringRecord, path: &Path) -> Result<usize, ExperimentError> {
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
pub(crate) fn write_sorted(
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
pub(crate) type FinishedRun = (usize, Vec<csv::StringRecord>, f64);

/// A summary cell's key: point values, quantity, estimator.
pub(crate) type CellKey = (Vec<String>, String, String);

/// How a sweep is run.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRun {
    /// Output folder.
    pub out: PathBuf,
    /// This machine's part (all without one).
    pub shard: Option<Shard>,
    /// Keep the finished runs of an earlier, interrupted sweep into the same folder.
    pub resume: bool,
    /// Start afresh over the finished runs of an earlier sweep's partial file (without it and
    /// without `resume`, a partial file is an error: its runs would be lost).
    pub overwrite: bool,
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
/// `stop` is polled before each run and at every step of one (an interrupt: finished runs stay
/// in the partial file, the runs it cut short are dropped).
pub fn run_scene_sweep(
    plan: &SweepPlan,
    how: &SweepRun,
    progress: impl Fn() + Sync,
    stop: impl Fn() -> bool + Sync,
) -> Result<SweepOutcome, ExperimentError> {
    crate::scene_run::prepare_out_dir(&how.out)?;
    let name = match how.shard {
        Some(s) => format!("{}-shard-{}-of-{}", plan.name, s.index, s.count),
        None => plan.name.clone(),
    };
    let final_path = how.out.join(format!("{name}.csv"));
    let partial_path = how.out.join(format!("{name}.partial.csv"));
    let header = header(plan);
    let mut kept: Vec<(usize, csv::StringRecord)> = Vec::new();
    if !how.resume && !how.overwrite && partial_path.exists() {
        return Err(ExperimentError::param(
            "--out",
            partial_path.display(),
            "a folder without an interrupted sweep's partial file: give --resume to keep its finished runs, or --overwrite to start afresh",
        ));
    }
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
            // The interrupt is honoured within a run, step by step; a run it cut short (or
            // that ended after it) is not a finished run: it is not written, and reruns on
            // `--resume`.
            let summary = run_scene_value(scene, &plan.spec.scene, &options, None, |_, _| !stop())?;
            if stop() {
                return Ok(None);
            }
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
