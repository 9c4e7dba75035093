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
