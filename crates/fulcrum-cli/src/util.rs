//! Helpers shared by the commands.

use anyhow::{Context, Result};
use fulcrum_experiments::read_toml;
use fulcrum_experiments::replay::EstimateConfigFile;
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// The flag SIGINT (Ctrl-C), SIGTERM (what CI runners and batch schedulers send) and SIGHUP (a
/// closed terminal) raise: every command ends the same clean way on any of them, after the step
/// or run in progress, with every finished row and the recording kept. Installed once.
pub fn interrupt_flag() -> Result<Arc<AtomicBool>> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    if let Some(f) = FLAG.get() {
        return Ok(f.clone());
    }
    let flag = Arc::new(AtomicBool::new(false));
    let raised = flag.clone();
    ctrlc::set_handler(move || raised.store(true, Ordering::SeqCst))
        .context("installing the SIGINT/SIGTERM/SIGHUP handler")?;
    Ok(FLAG.get_or_init(|| flag).clone())
}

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
