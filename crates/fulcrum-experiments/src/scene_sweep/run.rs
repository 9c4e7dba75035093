//! Running the grid in parallel: the tidy CSV, the partial file and `--resume`.

use super::*;
use crate::ExperimentError;
use crate::scene_run::{RunOptions, RunSummary, run_scene_value};
use rayon::prelude::*;
use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The quantity of the row that ends every run in a sweep CSV: the simulated seconds (mean, rms
/// and max) and the steps (samples) of the run. A run without it was cut short.
pub const RUN_END: &str = "simulated_s";

/// The CSV header of a sweep: `run`, the swept parameters, `seed_index`, `seed`, `quantity`,
/// `estimator`, `mean`, `rms`, `max`, `samples`, `planned_runs` (the sweep's size: what
/// `sweep-merge` and `--resume` check completeness against) and `sweep_id` (its identity,
/// [`SweepPlan::id`]).
pub fn header(plan: &SweepPlan) -> Vec<String> {
    let mut h = vec!["run".to_string()];
    h.extend(plan.spec.set.iter().map(|p| p.path.clone()));
    h.extend(["seed_index", "seed"].map(String::from));
    // A run's summary rows without their scene (the run names it), then the plan's size.
    h.extend(
        crate::summary::SummaryRow::HEADER[1..]
            .iter()
            .map(|c| c.to_string()),
    );
    h.push("planned_runs".into());
    h.push("sweep_id".into());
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
    let planned = plan.runs().to_string();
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
        rec.push_field(&planned);
        rec.push_field(&plan.id);
        lines.push(rec);
    }
    if let Some(d) = summary.hand.as_ref().and_then(|h| h.slide_distance) {
        let mut rec = csv::StringRecord::new();
        prefix(&mut rec);
        let d = num(d);
        let quantity = fulcrum_sim::expect::Quantity::StopDistance.name();
        for f in [quantity, "-", &d, &d, &d, "1", &planned, &plan.id] {
            rec.push_field(f);
        }
        lines.push(rec);
    }
    // The end of the run: written last, so a run without it is known to be incomplete.
    let mut rec = csv::StringRecord::new();
    prefix(&mut rec);
    let sim = num(summary.simulated);
    let steps = summary.steps.to_string();
    for f in [RUN_END, "-", &sim, &sim, &sim, &steps, &planned, &plan.id] {
        rec.push_field(f);
    }
    lines.push(rec);
    lines
}

/// The index of column `name` in a sweep CSV's header, or an error naming the file.
pub(crate) fn column(path: &Path, header: &[String], name: &str) -> Result<usize, ExperimentError> {
    header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| ExperimentError::MissingColumn {
            path: path.to_owned(),
            column: name.into(),
            header: header.join(","),
        })
}

/// One run's rows in a sweep CSV.
#[derive(Debug, Clone)]
pub(crate) struct RunBlock {
    pub run: usize,
    pub rows: Vec<csv::StringRecord>,
    /// Ends with the [`RUN_END`] row.
    pub complete: bool,
}

impl RunBlock {
    fn first_line(&self) -> u64 {
        self.rows
            .first()
            .and_then(|r| r.position())
            .map_or(0, |p| p.line())
    }
}

/// What every row of one sweep's CSV says alike: its size (`planned_runs`) and its identity
/// (`sweep_id`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct SweepMark {
    pub planned: usize,
    pub id: String,
}

/// Groups a sweep CSV's rows into runs and checks their shape: a run's rows are contiguous (runs
/// are appended whole), no run appears twice, only the last run may lack its [`RUN_END`] row
/// (a write cut by an interrupt), and every row names the same `planned_runs` and `sweep_id`.
/// Returns the runs in file order and the sweep's mark (none for a file without rows).
pub(crate) fn run_blocks(
    path: &Path,
    header: &[String],
    rows: Vec<csv::StringRecord>,
) -> Result<(Vec<RunBlock>, Option<SweepMark>), ExperimentError> {
    let col = |name: &str| column(path, header, name);
    let (q_col, planned_col, id_col) = (col("quantity")?, col("planned_runs")?, col("sweep_id")?);
    let mut mark: Option<SweepMark> = None;
    let mut blocks: Vec<RunBlock> = Vec::new();
    let mut seen = BTreeSet::new();
    for r in rows {
        let run = run_of(&r, path)?;
        let line = r.position().map_or(0, |p| p.line());
        let text = r.get(planned_col).unwrap_or("");
        let planned: usize = text.parse().map_err(|_| ExperimentError::NotANumber {
            path: path.to_owned(),
            line,
            column: "planned_runs".into(),
            value: text.into(),
        })?;
        if planned > super::plan::MAX_RUNS {
            return Err(ExperimentError::param(
                &format!("{}:{line}", path.display()),
                format!("planned_runs = {planned}"),
                "at most 10000000 runs (a sweep's most)",
            ));
        }
        let row = SweepMark {
            planned,
            id: r.get(id_col).unwrap_or("").to_owned(),
        };
        match &mark {
            None => mark = Some(row),
            Some(m) if *m != row => {
                return Err(ExperimentError::param(
                    &format!("{}:{line}", path.display()),
                    format!("planned_runs = {}, sweep_id = {}", row.planned, row.id),
                    &format!(
                        "planned_runs = {}, sweep_id = {} like the rows before it (rows of one sweep)",
                        m.planned, m.id
                    ),
                ));
            }
            Some(_) => {}
        }
        let ends = r.get(q_col) == Some(RUN_END);
        match blocks.last_mut() {
            Some(b) if b.run == run && !b.complete => {
                b.rows.push(r);
                b.complete = ends;
                continue;
            }
            Some(b) if !b.complete => {
                return Err(ExperimentError::param(
                    &path.display().to_string(),
                    format!("run {} (from line {})", b.run, b.first_line()),
                    &format!(
                        "a whole run: its rows stop without the `{RUN_END}` row that ends every run, and run {run} follows at line {line}"
                    ),
                ));
            }
            _ => {}
        }
        if !seen.insert(run) {
            return Err(ExperimentError::param(
                &format!("{}:{line}", path.display()),
                format!("run {run}"),
                "each run once (it appears earlier in the file)",
            ));
        }
        blocks.push(RunBlock {
            run,
            rows: vec![r],
            complete: ends,
        });
    }
    Ok((blocks, mark))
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
    let mut text = ExperimentError::read_text(path)?;
    if !text.ends_with('\n') {
        // An interrupted write: the last line is incomplete.
        let keep = text.rfind('\n').map_or(0, |i| i + 1);
        text.truncate(keep);
    }
    let mut r = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let header = crate::writers::csv_header(&mut r, path)?;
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

/// Sorts rows by run (stable: a run's rows keep their order) and writes them with `header`,
/// through a temporary file renamed into place (a failed write leaves no half file).
pub(crate) fn write_sorted(
    path: &Path,
    header: &[String],
    mut rows: Vec<(usize, csv::StringRecord)>,
) -> Result<(), ExperimentError> {
    rows.sort_by_key(|(run, _)| *run);
    let mut all = Vec::with_capacity(rows.len() + 1);
    all.push(csv::StringRecord::from(header.to_vec()));
    all.extend(rows.into_iter().map(|(_, r)| r));
    crate::writers::write_atomically(path, &csv_bytes(&all))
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
    /// Of those, finished now (fewer than `runs − resumed` when interrupted).
    pub ran: usize,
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
    if !how.resume && !how.overwrite && partial_path.exists() {
        return Err(ExperimentError::param(
            "--out",
            partial_path.display(),
            "a folder without an interrupted sweep's partial file: give --resume to keep its finished runs, or --overwrite to start afresh",
        ));
    }
    let kept = if how.resume {
        resumed_runs(plan, how.shard, &header, [&final_path, &partial_path])?
    } else {
        Vec::new()
    };
    let done: BTreeSet<usize> = kept.iter().map(|(r, _)| *r).collect();
    let owned = plan.runs_of(how.shard);
    let todo: Vec<usize> = owned
        .iter()
        .copied()
        .filter(|r| !done.contains(r))
        .collect();
    let sink = start_partial(&partial_path, &header, &kept)?;
    let results: Vec<Result<Option<FinishedRun>, ExperimentError>> = todo
        .par_iter()
        .map(|&run| sweep_one(plan, run, &sink, &partial_path, &progress, &stop))
        .collect();
    let mut simulated = 0.0;
    let mut rows = kept;
    let mut ran = 0;
    for r in results {
        if let Some((run, lines, sim)) = r? {
            simulated += sim;
            ran += 1;
            rows.extend(lines.into_iter().map(|l| (run, l)));
        }
    }
    let interrupted = done.len() + ran < owned.len();
    if !interrupted {
        write_sorted(&final_path, &header, rows)?;
        std::fs::remove_file(&partial_path).map_err(ExperimentError::io(&partial_path))?;
    }
    Ok(SweepOutcome {
        // Interrupted: the partial file holds every finished run; `--resume` continues.
        csv: if interrupted {
            partial_path
        } else {
            final_path
        },
        runs: owned.len(),
        resumed: done.len(),
        ran,
        simulated,
    })
}

/// `--resume`: the finished runs of `files` (the finished file, then the partial one) that
/// belong to this sweep and `shard`, each once; the run a stop cut short is dropped.
fn resumed_runs(
    plan: &SweepPlan,
    shard: Option<Shard>,
    header: &[String],
    files: [&Path; 2],
) -> Result<Vec<(usize, csv::StringRecord)>, ExperimentError> {
    let owned: BTreeSet<usize> = plan.runs_of(shard).into_iter().collect();
    let mut taken = BTreeSet::new();
    let mut kept = Vec::new();
    for p in files {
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
        let (blocks, mark) = run_blocks(p, &h, rows)?;
        if let Some(m) = mark {
            check_mark_matches_plan(plan, &m, p)?;
        }
        for b in blocks {
            check_run_matches_plan(plan, &b, &owned, p)?;
            // Only the partial file's last run can be cut (the one being appended when the
            // sweep was stopped): it is dropped and runs again.
            if !b.complete {
                continue;
            }
            // A run already kept from the finished file is not taken twice.
            if taken.insert(b.run) {
                kept.extend(b.rows.into_iter().map(|r| (b.run, r)));
            }
        }
    }
    Ok(kept)
}

/// A resumed file's `planned_runs` and `sweep_id` are this plan's.
fn check_mark_matches_plan(
    plan: &SweepPlan,
    m: &SweepMark,
    path: &Path,
) -> Result<(), ExperimentError> {
    if m.planned != plan.runs() {
        return Err(ExperimentError::param(
            &format!("--resume: {}", path.display()),
            format!("planned_runs = {}", m.planned),
            &format!("{} runs, the size of this sweep", plan.runs()),
        ));
    }
    if m.id != plan.id {
        return Err(ExperimentError::param(
            &format!("--resume: {}", path.display()),
            format!("sweep_id = {}", m.id),
            &format!(
                "sweep_id = {}, this sweep's (the same scene, seeds, --duration and --set values)",
                plan.id
            ),
        ));
    }
    Ok(())
}

/// Starts the partial file with the header and the `kept` runs; it then grows run by run,
/// through the sink returned.
fn start_partial(
    partial_path: &Path,
    header: &[String],
    kept: &[(usize, csv::StringRecord)],
) -> Result<Mutex<std::fs::File>, ExperimentError> {
    {
        let mut f = crate::writers::create_output(partial_path)?;
        let mut all = vec![csv::StringRecord::from(header.to_vec())];
        all.extend(kept.iter().map(|(_, r)| r.clone()));
        f.write_all(&csv_bytes(&all))
            .map_err(ExperimentError::io(partial_path))?;
    }
    Ok(Mutex::new(
        std::fs::OpenOptions::new()
            .append(true)
            .open(partial_path)
            .map_err(ExperimentError::io(partial_path))?,
    ))
}

/// One run of the sweep, appended to the partial file (`sink`) once finished; `None` when
/// `stop` was raised before or during it.
fn sweep_one(
    plan: &SweepPlan,
    run: usize,
    sink: &Mutex<std::fs::File>,
    partial_path: &Path,
    progress: &(impl Fn() + Sync),
    stop: &(impl Fn() -> bool + Sync),
) -> Result<Option<FinishedRun>, ExperimentError> {
    if stop() {
        return Ok(None);
    }
    let options = RunOptions {
        duration: plan.spec.duration,
        realtime: None,
    };
    let seeds = plan.seeds.len();
    let scene = plan.points[run / seeds]
        .scene
        .clone()
        .with_seed(plan.seeds[run % seeds]);
    // The interrupt is honoured within a run, step by step; a run it cut short (or that ended
    // after it) is not a finished run: it is not written, and reruns on `--resume`.
    let summary = run_scene_value(scene, &options, None, |_, _| !stop())?;
    if stop() {
        return Ok(None);
    }
    let lines = run_lines(plan, run, &summary);
    {
        let mut f = sink.lock().unwrap_or_else(|p| p.into_inner());
        f.write_all(&csv_bytes(&lines))
            .and_then(|_| f.flush())
            .map_err(ExperimentError::io(partial_path))?;
    }
    progress();
    Ok(Some((run, lines, summary.simulated)))
}

/// A kept run must be one this machine owns in this plan, with this plan's parameter values
/// and seed (a partial file from another sweep with the same header is refused, naming the run).
fn check_run_matches_plan(
    plan: &SweepPlan,
    block: &RunBlock,
    owned: &BTreeSet<usize>,
    path: &Path,
) -> Result<(), ExperimentError> {
    let where_ = || format!("--resume: {}:{}", path.display(), block.first_line());
    if !owned.contains(&block.run) {
        return Err(ExperimentError::param(
            &where_(),
            format!("run {}", block.run),
            &format!(
                "a run of this sweep{} (runs 0 to {})",
                if plan.runs_of(None).len() == owned.len() {
                    ""
                } else {
                    " and shard"
                },
                plan.runs().saturating_sub(1)
            ),
        ));
    }
    let seeds = plan.seeds.len();
    let (point, k) = (&plan.points[block.run / seeds], block.run % seeds);
    let mut expected: Vec<String> = point.values.clone();
    expected.push(k.to_string());
    expected.push(plan.seeds[k].to_string());
    for r in &block.rows {
        let got: Vec<&str> = (1..=expected.len())
            .map(|c| r.get(c).unwrap_or(""))
            .collect();
        if got != expected {
            return Err(ExperimentError::param(
                &where_(),
                format!("run {} with {}", block.run, got.join(",")),
                &format!(
                    "this sweep's run {}: {} (the same --set values and seeds)",
                    block.run,
                    expected.join(",")
                ),
            ));
        }
    }
    Ok(())
}
