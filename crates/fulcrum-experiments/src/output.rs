//! Output folders.

use crate::ExperimentError;
use std::path::PathBuf;

/// Which runs get a per-step CSV trace (and its sidecar TOML).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Traces {
    /// None.
    None,
    /// The first seed of every level (default): enough to replay and inspect, a tenth of the
    /// disk of `All` for the default sweeps (about 2.3 MB per 6 s run).
    #[default]
    FirstSeed,
    /// Every run.
    All,
}

impl Traces {
    /// Does the run with this seed index get a trace?
    pub fn wants(self, seed_index: usize) -> bool {
        match self {
            Self::None => false,
            Self::FirstSeed => seed_index == 0,
            Self::All => true,
        }
    }
}

/// Where an experiment writes, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputOptions {
    /// The folder (created with its parents if missing).
    pub dir: PathBuf,
    /// Which runs write a per-step trace.
    pub traces: Traces,
    /// Draw the PNG figures.
    pub plots: bool,
    /// Record every traced run to rerun too (`runs/<name>.rrd`).
    pub rrd: bool,
}

impl OutputOptions {
    /// Everything into `dir`.
    pub fn all(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            traces: Traces::All,
            plots: true,
            rrd: false,
        }
    }

    /// Creates the folder (and `runs/` when traces are on) and checks it is writable, before any
    /// run starts.
    pub fn prepare(&self) -> Result<(), ExperimentError> {
        crate::writers::writable_dir_for("--out", &self.dir)?;
        if self.traces != Traces::None {
            crate::writers::writable_dir_for("--out", &self.runs_dir())?;
        }
        Ok(())
    }

    /// The folder of per-run traces.
    pub fn runs_dir(&self) -> PathBuf {
        self.dir.join("runs")
    }
}

pub use crate::writers::write_rows;
