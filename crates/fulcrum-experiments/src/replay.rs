//! `fulcrum estimate`: the estimators over a measurement stream recorded elsewhere.

use crate::ExperimentError;
use crate::writers::{RowSink, RowWriter, xyz};
use fulcrum_estimation::{MeasurementLog, Sample};
use fulcrum_sim::EstimatorsConfig;
use std::path::Path;

pub use crate::writers::{EstimateConfigFile, read_toml, write_toml};

/// Samples of a replay skipped for one reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skipped {
    /// The reason ([`fulcrum_estimation::InvalidSample::reason`]).
    pub reason: &'static str,
    /// Rows skipped for it.
    pub rows: u64,
    /// The first such line of the input (1-based, the header is line 1).
    pub first_line: u64,
}

/// Measurements one estimator refused (valid samples it could not use: out of order, a
/// degenerate geometry, a gated outlier, …); its estimate held its previous value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused {
    /// The estimator's output label.
    pub label: String,
    /// Measurements refused.
    pub rows: u64,
}

/// What a replay did: every row is either used or counted here, nothing is ignored silently.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySummary {
    /// Data rows read.
    pub rows: u64,
    /// Rows fed to the estimators.
    pub used: u64,
    /// Rows skipped, by reason, in order of first occurrence.
    pub skipped: Vec<Skipped>,
    /// Per estimator with refusals: how many valid measurements it refused.
    pub refused: Vec<Refused>,
    /// Fulcrum output labels written.
    pub labels: Vec<String>,
}

impl ReplaySummary {
    /// Rows skipped for any reason.
    pub fn skipped_rows(&self) -> u64 {
        self.skipped.iter().map(|s| s.rows).sum()
    }
}

/// The estimators over a stream of samples, row by row, into any [`RowSink`]: what `fulcrum
/// estimate` and the Python `fulcrum.estimate` share. Every row gives one output row (`t`, every
/// fulcrum estimate, every tip estimate); a row the estimators cannot use is counted by reason.
pub struct Replay {
    bank: fulcrum_estimation::EstimatorBank,
    rows: u64,
    skipped: Vec<Skipped>,
}

impl Replay {
    /// The configured estimators, before any sample.
    pub fn new(config: &EstimatorsConfig) -> Result<Self, ExperimentError> {
        Ok(Self {
            bank: config.build()?,
            rows: 0,
            skipped: Vec::new(),
        })
    }

    /// The output columns: `t`, `<label>_x/_y/_z` per fulcrum estimate, `tip_<label>_x/_y/_z`
    /// per tip estimate.
    pub fn header(&self) -> Vec<String> {
        let mut out = vec!["t".to_string()];
        self.bank.fulcrum_labels().for_each(|l| out.extend(xyz(l)));
        self.bank
            .tip_labels()
            .for_each(|l| out.extend(xyz(&format!("tip_{l}"))));
        out
    }

    /// Feeds the sample of input line `line` and writes its output row's fields to `out`.
    pub fn push(&mut self, line: u64, sample: &Sample, out: &mut impl RowSink) {
        if let Err(e) = self.bank.update(sample) {
            match self.skipped.iter_mut().find(|s| s.reason == e.reason()) {
                Some(s) => s.rows += 1,
                None => self.skipped.push(Skipped {
                    reason: e.reason(),
                    rows: 1,
                    first_line: line,
                }),
            }
        }
        self.rows += 1;
        out.number(sample.t);
        for o in self.bank.outputs() {
            out.point(o.fulcrum_world.as_ref());
        }
        for (_, tip) in self.bank.tips() {
            out.point(tip.as_ref());
        }
    }

    /// What the replay did so far.
    pub fn summary(&self) -> ReplaySummary {
        ReplaySummary {
            rows: self.rows,
            used: self.bank.stats().accepted,
            skipped: self.skipped.clone(),
            refused: self
                .bank
                .outputs()
                .iter()
                .filter(|o| o.rejected > 0)
                .map(|o| Refused {
                    label: o.label.clone(),
                    rows: o.rejected,
                })
                .collect(),
            labels: self.bank.fulcrum_labels().map(str::to_owned).collect(),
        }
    }
}

/// Runs the configured estimators over `input` (columns `t, p_x, p_y, p_z, i_x, i_y, i_z` in
/// the world frame; other columns are ignored; an empty field is a missing value) and writes,
/// per row, every fulcrum estimate and every tip estimate to `output`.
///
/// A row the estimators cannot use (missing, non-finite, out of range, zero direction, earlier
/// than the previous row) is written with the estimates held and counted by reason with its
/// first line; a field that is not a number stops the replay naming its line. On any error the
/// rows before it are already written and flushed.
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
    let mut replay = Replay::new(config)?;
    let log_error = |error| ExperimentError::Log {
        path: input.to_owned(),
        error,
    };
    let mut log = MeasurementLog::open(input).map_err(log_error)?;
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
    let mut writer = RowWriter::create(output, &replay.header())?;
    while let Some(row) = log.next_row() {
        let row = match row {
            Ok(row) => row,
            Err(e) => {
                writer.flush()?;
                return Err(log_error(e));
            }
        };
        replay.push(row.line, &row.sample, &mut writer);
        writer.end_row()?;
    }
    writer.flush()?;
    Ok(replay.summary())
}
