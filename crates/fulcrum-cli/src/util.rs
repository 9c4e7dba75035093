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
    progress(len as u64, "{pos}/{len} runs")
}

/// The one progress bar of every command: elapsed, bar, `what` (an indicatif template part,
/// e.g. `{percent}% simulated`), ETA.
pub fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{spinner}} [{{elapsed_precise}}] {{bar:40}} {what}, ETA {{eta}}"
        ))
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

/// Exit code: an expectation failed (or regressed against the baseline).
pub const EXIT_EXPECTATION_FAILED: u8 = 3;
/// Exit code: interrupted before the expectations could be checked.
pub const EXIT_INTERRUPTED: u8 = 4;

/// Not an error of the program but its verdict: the run worked and its numbers did not pass
/// (or could not be checked). `main` exits with `code` and prints `message`.
#[derive(Debug)]
pub struct Verdict {
    pub code: u8,
    pub message: String,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Verdict {}

/// The table of a scene's checked expectations.
pub fn print_checks(checks: &[fulcrum_experiments::expect::Check]) {
    let width = checks
        .iter()
        .map(|c| c.id.chars().count())
        .max()
        .unwrap_or(0)
        .clamp(11, 60);
    outln!(
        "{:<8} {:<width$} {:>12} {:>14} {:>12}",
        "result",
        "expectation",
        "value",
        "bound",
        "margin"
    );
    for c in checks {
        outln!(
            "{:<8} {:<width$} {:>12} {:>14} {:>12}",
            c.status.name(),
            c.id,
            c.value.map_or("-".into(), |v| c.show(v)),
            c.bound_shown(),
            c.margin.map_or("-".into(), |m| c.show(m)),
        );
        if let Some(n) = &c.note {
            outln!("         ({n})");
        }
    }
}
