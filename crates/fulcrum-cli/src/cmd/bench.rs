//! `fulcrum bench`: the performance report.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct BenchArgs {
    /// Rounds of each measurement.
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    /// The default scene.
    #[arg(long, default_value = "scenes/circle.toml")]
    scene: PathBuf,
    /// Simulated seconds of each real-time-factor run.
    #[arg(long, default_value_t = 10.0)]
    scene_seconds: f64,
}

pub fn bench(args: BenchArgs) -> Result<()> {
    use fulcrum_experiments::bench::{BenchOptions, format_report, run_bench};
    let options = BenchOptions {
        rounds: args.rounds,
        scene: args.scene.clone(),
        scene_seconds: args.scene_seconds,
        ..BenchOptions::default()
    };
    let timings = run_bench(&options, |s| eprintln!("timing: {s}"))?;
    out!(
        "{}",
        format_report(&timings, rayon::current_num_threads(), &args.scene)
    );
    Ok(())
}
