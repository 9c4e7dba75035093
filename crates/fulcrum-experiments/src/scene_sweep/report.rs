//! The mean ± std table over seeds and the plots.

use super::*;
use crate::ExperimentError;
use crate::plot::plot_lines;
use crate::stats::Spread;
use fulcrum_sim::expect::Quantity;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    let col = |name: &str| column(path, &header, name);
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
            Quantity::FulcrumError,
            Quantity::TipError,
            Quantity::WallPenetrationTrue,
            Quantity::StopDistance,
        ]
        .map(Quantity::name)
        {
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

impl SweepPlan {
    /// What `fulcrum sweep` says of its plan, checked in `checked_in_s` s: its points, seeds and
    /// runs, and the `owned` runs of this machine's `shard`.
    pub fn summary_line(&self, shard: Option<Shard>, owned: usize, checked_in_s: f64) -> String {
        format!(
            "{}: {} points × {} seeds = {} runs{} (checked in {:.2} s)",
            self.name,
            self.points.len(),
            self.seeds.len(),
            self.runs(),
            shard.map_or(String::new(), |s| format!(
                ", shard {}/{}: {owned} of them",
                s.index, s.count
            )),
            checked_in_s
        )
    }
}

impl SweepOutcome {
    /// What `fulcrum sweep` says of the runs it made in `wall_s` s: their rate, the real-time
    /// factor over all cores, and the runs kept from an interrupted sweep.
    pub fn summary_line(&self, wall_s: f64) -> String {
        format!(
            "{} runs in {:.2} s ({:.2} runs/s, {:.0}× real time over all cores){}",
            self.ran,
            wall_s,
            self.ran as f64 / wall_s,
            self.simulated / wall_s,
            if self.resumed > 0 {
                format!("; {} kept from the interrupted sweep", self.resumed)
            } else {
                String::new()
            }
        )
    }

    /// What is said when the sweep was interrupted: the finished runs are kept, `--resume`
    /// runs the rest.
    pub fn interrupted_message(&self) -> String {
        format!(
            "interrupted: {} runs finished now, {} in all, are in {}; run again with --resume",
            self.ran,
            self.resumed + self.ran,
            self.csv.display()
        )
    }
}

/// The terminal table of a sweep's cells ([`summarise_sweep`]), line by line: per quantity (in
/// mm, s or N), a row per point and a column per estimator, mean ± std over seeds.
pub fn sweep_table(params: &[String], cells: &[SweepCell]) -> Vec<String> {
    let mut quantities: Vec<&str> = Vec::new();
    for c in cells {
        if !quantities.contains(&c.quantity.as_str()) {
            quantities.push(&c.quantity);
        }
    }
    let mut lines = Vec::new();
    for q in quantities {
        quantity_table(q, params, cells, &mut lines);
    }
    lines
}

/// One quantity's part of [`sweep_table`]: a heading (after a blank line), the columns, a row
/// per point.
fn quantity_table(q: &str, params: &[String], cells: &[SweepCell], lines: &mut Vec<String>) {
    let (unit, scale) = match q.rsplit('_').next() {
        Some("m") => ("mm", 1e3),
        Some("s") => ("s", 1.0),
        _ => ("N", 1.0),
    };
    let mut labels: Vec<&str> = Vec::new();
    let mut points: Vec<&Vec<String>> = Vec::new();
    for c in cells.iter().filter(|c| c.quantity == q) {
        if !labels.contains(&c.estimator.as_str()) {
            labels.push(&c.estimator);
        }
        if !points.contains(&&c.values) {
            points.push(&c.values);
        }
    }
    lines.push(format!("\n{q} ({unit}, mean ± std over seeds)"));
    let mut head = format!("{:>28}", params.join(" "));
    for l in &labels {
        head.push_str(&format!(" {l:>20}"));
    }
    lines.push(head);
    for v in points {
        let mut row = format!("{:>28}", v.join(" "));
        for l in &labels {
            match cells
                .iter()
                .find(|c| c.quantity == q && &c.estimator == l && &c.values == v)
            {
                Some(c) => row.push_str(&format!(
                    " {:>20}",
                    format!("{:.3} ± {:.3}", c.spread.mean * scale, c.spread.std * scale)
                )),
                None => row.push_str(&format!(" {:>20}", "-")),
            }
        }
        lines.push(row);
    }
}

/// What is said of a sweep's plots: how many were drawn into `dir`, or, when none could be,
/// that its parameters' values are not numbers (a figure draws a quantity against a number:
/// `--set-file body_wall=soft.toml,stiff.toml` has none).
pub fn plots_line(params: &[String], cells: &[SweepCell], files: &[PathBuf], dir: &Path) -> String {
    let textual: Vec<&str> = params
        .iter()
        .enumerate()
        .filter(|(k, _)| cells.iter().any(|c| c.values[*k].parse::<f64>().is_err()))
        .map(|(_, p)| p.as_str())
        .collect();
    if files.is_empty() && !textual.is_empty() {
        format!(
            "\nno plot: a plot draws a quantity against a numeric parameter, and {} took values that are not numbers (the table above compares them)",
            textual.join(", ")
        )
    } else {
        format!("\n{} plots -> {}", files.len(), dir.display())
    }
}
