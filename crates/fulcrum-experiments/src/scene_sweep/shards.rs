//! `--shard K/N` and joining the shards' CSVs.

use super::*;
use crate::ExperimentError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

    pub(crate) fn owns(&self, run: usize) -> bool {
        run % self.count == self.index - 1
    }
}

/// Joins the CSVs of a sweep's shards into `output`: the file one machine would have written
/// (rows sorted by run). Refuses, naming the file and the run: different headers or sweep
/// sizes, a run cut short (no end row), a run in two shards or twice in one, a run outside the
/// sweep, and a missing run. Returns the number of runs.
pub fn merge_shards(inputs: &[PathBuf], output: &Path) -> Result<usize, ExperimentError> {
    let mut header: Option<Vec<String>> = None;
    let mut planned: Option<(usize, &Path)> = None;
    let mut rows: Vec<(usize, csv::StringRecord)> = Vec::new();
    let mut owner: BTreeMap<usize, &Path> = BTreeMap::new();
    for p in inputs {
        let (h, recs) = read_rows(p)?;
        match &header {
            None => header = Some(h.clone()),
            Some(first) if *first != h => {
                return Err(ExperimentError::param(
                    &p.display().to_string(),
                    h.join(","),
                    "the same header as the other shards (the same sweep)",
                ));
            }
            Some(_) => {}
        }
        let (blocks, n) = run_blocks(p, &h, recs)?;
        match (planned, n) {
            (None, Some(n)) => planned = Some((n, p)),
            (Some((first, from)), Some(n)) if first != n => {
                return Err(ExperimentError::param(
                    &p.display().to_string(),
                    format!("planned_runs = {n}"),
                    &format!(
                        "planned_runs = {first} as in {} (shards of one sweep)",
                        from.display()
                    ),
                ));
            }
            _ => {}
        }
        for b in blocks {
            if !b.complete {
                return Err(ExperimentError::param(
                    &p.display().to_string(),
                    format!("run {}", b.run),
                    &format!(
                        "a whole run: it was cut short (no `{RUN_END}` row), the shard was interrupted; finish it with its `fulcrum sweep … --shard K/N --resume`"
                    ),
                ));
            }
            if let Some(other) = owner.insert(b.run, p) {
                return Err(ExperimentError::param(
                    &p.display().to_string(),
                    format!("run {}", b.run),
                    &format!("in one shard only (also in {})", other.display()),
                ));
            }
            rows.extend(b.rows.into_iter().map(|r| (b.run, r)));
        }
    }
    let Some(header) = header else {
        return Err(ExperimentError::param(
            "sweep-merge",
            "no inputs",
            "at least one CSV",
        ));
    };
    let Some((planned, _)) = planned else {
        return Err(ExperimentError::param(
            "sweep-merge",
            "no runs in the inputs",
            "the shards' finished runs",
        ));
    };
    if let Some((&run, p)) = owner.iter().find(|(r, _)| **r >= planned) {
        return Err(ExperimentError::param(
            &p.display().to_string(),
            format!("run {run}"),
            &format!("a run of the sweep (0 to {})", planned - 1),
        ));
    }
    let missing: Vec<usize> = (0..planned).filter(|r| !owner.contains_key(r)).collect();
    if let Some(&first) = missing.first() {
        let shown: Vec<String> = missing.iter().take(5).map(|r| r.to_string()).collect();
        return Err(ExperimentError::param(
            "sweep-merge",
            format!(
                "{} of {planned} runs missing (run {}{})",
                missing.len(),
                shown.join(", "),
                if missing.len() > 5 { ", …" } else { "" }
            ),
            &format!(
                "every run of the sweep: a shard is missing or unfinished (with N shards, run {first} is shard ({first} mod N) + 1's)"
            ),
        ));
    }
    write_sorted(output, &header, rows)?;
    Ok(planned)
}
