//! `--shard K/N` and joining the shards' CSVs.

use super::*;
use crate::ExperimentError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The most shards of a sweep or a scene test (a sweep has at most
/// [`super::plan::MAX_RUNS`] runs).
pub const MAX_SHARDS: usize = 10_000_000;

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
        let bad = || {
            ExperimentError::param(
                "--shard",
                text,
                "K/N with 1 ≤ K ≤ N ≤ 10000000, e.g. 2/8, or slurm (an array task's shard)",
            )
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if index == 0 || index > count || count > MAX_SHARDS {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// The `--shard` flag: `K/N`, or `slurm` for this task of a Slurm job array (see
    /// [`Shard::from_slurm`], read from the process's environment).
    pub fn from_arg(text: &str) -> Result<Self, ExperimentError> {
        if text.trim() == "slurm" {
            Self::from_slurm(|name| std::env::var(name).ok())
        } else {
            Self::parse(text)
        }
    }

    /// This task's shard of a Slurm job array, from its environment (`var` looks a variable
    /// up): the array must be contiguous (`--array=1-8` or `0-7`, a `%` throttle allowed), and
    /// task `SLURM_ARRAY_TASK_ID` is shard `ID − MIN + 1` of `SLURM_ARRAY_TASK_COUNT`. Anything
    /// else (not in an array, a step or a list of indices, values that disagree) is refused,
    /// naming the variable: a shard that ran the wrong runs would only show at the merge.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Self, ExperimentError> {
        let number = |name: &str| -> Result<Option<usize>, ExperimentError> {
            var(name)
                .filter(|text| !text.trim().is_empty() || name != "SLURM_ARRAY_TASK_STEP")
                .map(|text| {
                    text.trim().parse::<usize>().map_err(|_| {
                        ExperimentError::param(
                            &format!("--shard slurm: {name}"),
                            &text,
                            "a whole number (as Slurm sets it)",
                        )
                    })
                })
                .transpose()
        };
        let need = |name: &str| -> Result<usize, ExperimentError> {
            number(name)?.ok_or_else(|| {
                ExperimentError::param(
                    &format!("--shard slurm: {name}"),
                    "not set",
                    "set by Slurm in a job array's task (submit with sbatch --array=1-N; outside one, give --shard K/N)",
                )
            })
        };
        let id = need("SLURM_ARRAY_TASK_ID")?;
        let count = need("SLURM_ARRAY_TASK_COUNT")?;
        let min = need("SLURM_ARRAY_TASK_MIN")?;
        let max = need("SLURM_ARRAY_TASK_MAX")?;
        if let Some(step) = number("SLURM_ARRAY_TASK_STEP")?.filter(|&s| s != 1) {
            return Err(ExperimentError::param(
                "--shard slurm: SLURM_ARRAY_TASK_STEP",
                step,
                "1: a contiguous array (--array=1-N), one task per shard",
            ));
        }
        if count == 0 || max < min || max - min + 1 != count || count > MAX_SHARDS {
            return Err(ExperimentError::param(
                "--shard slurm: SLURM_ARRAY_TASK_COUNT",
                format!("{count} (SLURM_ARRAY_TASK_MIN = {min}, SLURM_ARRAY_TASK_MAX = {max})"),
                "MAX − MIN + 1 tasks: a contiguous array (--array=1-N), one task per shard",
            ));
        }
        if !(min..=max).contains(&id) {
            return Err(ExperimentError::param(
                "--shard slurm: SLURM_ARRAY_TASK_ID",
                id,
                &format!("in [SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_MAX] = [{min}, {max}]"),
            ));
        }
        Ok(Self {
            index: id - min + 1,
            count,
        })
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
    let mut planned: Option<(SweepMark, &Path)> = None;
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
        let (blocks, mark) = run_blocks(p, &h, recs)?;
        match (&planned, mark) {
            (None, Some(m)) => planned = Some((m, p)),
            (Some(first), Some(m)) => same_sweep(first, &m, &blocks, p)?,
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
    let Some((SweepMark { planned, .. }, _)) = planned else {
        return Err(ExperimentError::param(
            "sweep-merge",
            "no runs in the inputs",
            "the shards' finished runs",
        ));
    };
    every_run(&owner, planned)?;
    write_sorted(output, &header, rows)?;
    Ok(planned)
}

/// A shard's mark `m` (its runs `blocks`, read from `p`) is the first shard's (`first`, read
/// from its file): the same size and sweep id.
fn same_sweep(
    (first, from): &(SweepMark, &Path),
    m: &SweepMark,
    blocks: &[RunBlock],
    p: &Path,
) -> Result<(), ExperimentError> {
    if first.planned != m.planned {
        return Err(ExperimentError::param(
            &p.display().to_string(),
            format!("planned_runs = {}", m.planned),
            &format!(
                "planned_runs = {} as in {} (shards of one sweep)",
                first.planned,
                from.display()
            ),
        ));
    }
    if first.id != m.id {
        let run = blocks.first().map_or(0, |b| b.run);
        return Err(ExperimentError::param(
            &p.display().to_string(),
            format!("run {run} of sweep_id = {}", m.id),
            &format!(
                "sweep_id = {} as in {} (shards of one sweep: the same scene, seeds, --duration and --set values)",
                first.id,
                from.display()
            ),
        ));
    }
    Ok(())
}

/// The runs of the shards (`owner`: the file of each) are the sweep's `planned` runs: none
/// beyond them, none missing.
fn every_run(owner: &BTreeMap<usize, &Path>, planned: usize) -> Result<(), ExperimentError> {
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
    Ok(())
}

#[cfg(test)]
mod slurm_tests {
    use super::Shard;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            pairs
                .iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        }
    }

    fn array(id: &str, min: &str, max: &str, count: &str) -> Result<Shard, String> {
        let vars = [
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_MIN", min),
            ("SLURM_ARRAY_TASK_MAX", max),
            ("SLURM_ARRAY_TASK_COUNT", count),
        ];
        Shard::from_slurm(env(&vars)).map_err(|e| e.to_string())
    }

    #[test]
    fn an_array_from_one_or_from_zero_gives_shards_1_to_n() {
        assert_eq!(array("1", "1", "3", "3"), Ok(Shard { index: 1, count: 3 }));
        assert_eq!(array("3", "1", "3", "3"), Ok(Shard { index: 3, count: 3 }));
        assert_eq!(array("0", "0", "7", "8"), Ok(Shard { index: 1, count: 8 }));
        assert_eq!(array("7", "0", "7", "8"), Ok(Shard { index: 8, count: 8 }));
    }

    #[test]
    fn outside_an_array_or_a_gapped_array_is_refused_naming_the_variable() {
        let e = Shard::from_slurm(|_| None).expect_err("no array");
        assert!(e.to_string().contains("SLURM_ARRAY_TASK_ID"), "{e}");
        // --array=1,3,5: three tasks over five indices.
        let e = array("3", "1", "5", "3").expect_err("a list");
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT"), "{e}");
        let e = array("9", "1", "3", "3").expect_err("outside");
        assert!(e.contains("SLURM_ARRAY_TASK_ID") && e.contains('9'), "{e}");
        let e = array("x", "1", "3", "3").expect_err("not a number");
        assert!(e.contains("SLURM_ARRAY_TASK_ID") && e.contains('x'), "{e}");
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ];
        let e = Shard::from_slurm(env(&vars)).expect_err("a step");
        assert!(e.to_string().contains("SLURM_ARRAY_TASK_STEP"), "{e}");
    }
}
