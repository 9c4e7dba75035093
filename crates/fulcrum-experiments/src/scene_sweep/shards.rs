//! `--shard K/N` and joining the shards' CSVs.

use super::*;
use crate::ExperimentError;
use std::collections::{BTreeMap, BTreeSet};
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
