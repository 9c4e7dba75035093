//! Helpers shared by the commands.

use anyhow::{Context, Result};
use fulcrum_experiments::read_toml;
use fulcrum_experiments::replay::EstimateConfigFile;
use indicatif::{ProgressBar, ProgressStyle};

pub fn progress_bar(len: usize) -> ProgressBar {
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} runs, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

pub fn estimators_from(path: &std::path::Path) -> Result<fulcrum_sim::EstimatorsConfig> {
    let file: EstimateConfigFile = read_toml(path)?;
    file.estimators
        .build()
        .with_context(|| format!("{}: invalid estimator configuration", path.display()))?;
    Ok(file.estimators)
}
