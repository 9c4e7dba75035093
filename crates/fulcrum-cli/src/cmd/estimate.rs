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
    let config = match &args.config {
        Some(c) => estimators_from(c)?,
        None => fulcrum_sim::EstimatorsConfig::default(),
    };
    let started = Instant::now();
    let s = replay_csv(&args.input, &config, &args.output)?;
    println!(
        "{} rows ({} skipped as missing or invalid) through {} in {:.3} s -> {}",
        s.rows,
        s.invalid,
        s.labels.join(", "),
        started.elapsed().as_secs_f64(),
        args.output.display()
    );
    Ok(())
}
