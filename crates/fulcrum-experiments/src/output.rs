//! Output folders.

use crate::ExperimentError;
use std::path::{Path, PathBuf};

/// Where an experiment writes, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputOptions {
    /// The folder (created with its parents if missing).
    pub dir: PathBuf,
    /// Write a per-step CSV (and its sidecar TOML) for every run.
    pub traces: bool,
    /// Draw the PNG figures.
    pub plots: bool,
}

impl OutputOptions {
    /// Everything into `dir`.
    pub fn all(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            traces: true,
            plots: true,
        }
    }

    /// Creates the folder (and `runs/` when traces are on) and checks it is writable, before any
    /// run starts.
    pub fn prepare(&self) -> Result<(), ExperimentError> {
        let mk = |p: &Path| std::fs::create_dir_all(p).map_err(ExperimentError::io(p));
        mk(&self.dir)?;
        if self.traces {
            mk(&self.runs_dir())?;
        }
        let probe = self.dir.join(".fulcrum-write-probe");
        std::fs::write(&probe, b"").map_err(ExperimentError::io(&self.dir))?;
        let _ = std::fs::remove_file(&probe);
        Ok(())
    }

    /// The folder of per-run traces.
    pub fn runs_dir(&self) -> PathBuf {
        self.dir.join("runs")
    }
}
