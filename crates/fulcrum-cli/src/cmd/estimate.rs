//! `fulcrum estimate`: the estimators over a recorded stream.

use crate::util::estimators_from;
use anyhow::Result;
use clap::Args;
use fulcrum_experiments::replay_csv;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct EstimateArgs {
    /// Input CSV with columns t, p_x, p_y, p_z, i_x, i_y, i_z (world frame, SI); empty = missing.
    #[arg(long)]
    input: PathBuf,
    /// Estimator configuration (TOML with an `[estimators]` table); the paper's defaults if omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output CSV (its folder must exist).
    #[arg(long)]
    output: PathBuf,
}

pub fn estimate(args: EstimateArgs) -> Result<()> {
    // Its own check names the flags (`--output` is its `--input`); the guard also catches the
    // same file by another name (a hard link) or the configuration.
    fulcrum_experiments::writers::guard_inputs(
        std::iter::once(args.input.as_path()).chain(args.config.as_deref()),
    );
    let config = match &args.config {
        Some(c) => estimators_from(c)?,
        None => fulcrum_sim::EstimatorsConfig::default(),
    };
    let started = Instant::now();
    let s = replay_csv(&args.input, &config, &args.output)?;
    outln!(
        "{} rows ({} used, {} skipped) through {} in {:.3} s -> {}",
        s.rows,
        s.used,
        s.skipped_rows(),
        s.labels.join(", "),
        started.elapsed().as_secs_f64(),
        args.output.display()
    );
    // Every row is used or accounted for: a skipped row holds the estimates (it is still
    // written), a refused measurement leaves that estimator's estimate as it was.
    for k in &s.skipped {
        outln!(
            "  skipped {} rows: {} (first at line {})",
            k.rows,
            k.reason,
            k.first_line
        );
    }
    for r in &s.refused {
        outln!(
            "  {} refused {} of the used rows (out of order, degenerate geometry or gated); its estimate held",
            r.label,
            r.rows
        );
    }
    Ok(())
}
