//! `fulcrum estimate`: the estimators over a measurement stream recorded elsewhere.

use crate::ExperimentError;
use crate::writers::{MEASUREMENT_COLUMNS, RowWriter, xyz};
use fulcrum_estimation::Sample;
use fulcrum_sim::EstimatorsConfig;
use nalgebra::Vector3;

use std::path::Path;

pub use crate::writers::{EstimateConfigFile, read_toml, write_toml};

/// What a replay did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySummary {
    /// Data rows read.
    pub rows: u64,
    /// Rows skipped as missing or invalid (empty fields, NaN, infinite, zero direction).
    pub invalid: u64,
    /// Fulcrum output labels written.
    pub labels: Vec<String>,
}

/// Runs the configured estimators over `input` (columns `t, p_x, p_y, p_z, i_x, i_y, i_z` in
/// the world frame; other columns are ignored; an empty field is a missing value) and writes,
/// per row, every fulcrum estimate and every tip estimate to `output`.
///
/// On a malformed row the rows before it are already written and flushed.
pub fn replay_csv(
    input: &Path,
    config: &EstimatorsConfig,
    output: &Path,
) -> Result<ReplaySummary, ExperimentError> {
    // Writing the output would truncate the input before it is read.
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    if same(input, output) {
        return Err(ExperimentError::param(
            "--output",
            output.display(),
            "a file other than --input (it would be overwritten before it is read)",
        ));
    }
    let mut bank = config.build()?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(input)
        .map_err(ExperimentError::csv(input))?;
    let header = reader
        .headers()
        .map_err(ExperimentError::csv(input))?
        .clone();
    let mut columns = [0usize; 7];
    for (slot, name) in columns.iter_mut().zip(MEASUREMENT_COLUMNS) {
        *slot = header.iter().position(|h| h == name).ok_or_else(|| {
            ExperimentError::MissingColumn {
                path: input.to_owned(),
                column: name.into(),
                header: header.iter().collect::<Vec<_>>().join(","),
            }
        })?;
    }
    if let Some(parent) = output.parent().filter(|p| !p.as_os_str().is_empty())
        && !parent.is_dir()
    {
        return Err(ExperimentError::Io {
            path: parent.to_owned(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "output folder does not exist",
            ),
        });
    }
    let labels: Vec<String> = bank.fulcrum_labels().map(str::to_owned).collect();
    let tip_labels: Vec<String> = bank.tip_labels().map(str::to_owned).collect();
    let mut out_header = vec!["t".to_string()];
    labels.iter().for_each(|l| out_header.extend(xyz(l)));
    tip_labels
        .iter()
        .for_each(|l| out_header.extend(xyz(&format!("tip_{l}"))));
    let mut writer = RowWriter::create(output, &out_header)?;

    let mut record = csv::StringRecord::new();
    let mut rows = 0;
    loop {
        match reader.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => {
                writer.flush()?;
                return Err(ExperimentError::Csv {
                    path: input.to_owned(),
                    source: e,
                });
            }
        }
        let line = record.position().map_or(0, |p| p.line());
        let mut v = [0.0; 7];
        for (k, (&col, name)) in columns.iter().zip(MEASUREMENT_COLUMNS).enumerate() {
            let text = record.get(col).unwrap_or("");
            v[k] = if text.is_empty() {
                f64::NAN
            } else {
                match text.parse::<f64>() {
                    Ok(x) => x,
                    Err(_) => {
                        writer.flush()?;
                        return Err(ExperimentError::NotANumber {
                            path: input.to_owned(),
                            line,
                            column: name.into(),
                            value: text.into(),
                        });
                    }
                }
            };
        }
        let sample = Sample {
            t: v[0],
            p_world: Vector3::new(v[1], v[2], v[3]),
            dir_world: Vector3::new(v[4], v[5], v[6]),
        };
        let _ = bank.update(&sample);
        rows += 1;
        writer.number(sample.t);
        for o in bank.outputs() {
            writer.point(o.fulcrum_world.as_ref());
        }
        for (_, tip) in bank.tips() {
            writer.point(tip.as_ref());
        }
        writer.end_row()?;
    }
    writer.flush()?;
    Ok(ReplaySummary {
        rows,
        invalid: bank.stats().invalid,
        labels,
    })
}
