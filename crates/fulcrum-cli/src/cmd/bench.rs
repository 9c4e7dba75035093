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
    /// The scene whose fixtures are timed (the step against `--wall-scene`'s, the query of
    /// its largest mesh).
    #[arg(long, default_value = "scenes/haptic-organs.toml")]
    fixture_scene: PathBuf,
    /// The same task with the wall alone.
    #[arg(long, default_value = "scenes/haptic-rigid.toml")]
    wall_scene: PathBuf,
}

pub fn bench(args: BenchArgs) -> Result<()> {
    use fulcrum_experiments::bench::{BenchOptions, format_report, run_bench};
    let options = BenchOptions {
        rounds: args.rounds,
        scene: args.scene.clone(),
        scene_seconds: args.scene_seconds,
        fixture_scene: args.fixture_scene,
        wall_scene: args.wall_scene,
        ..BenchOptions::default()
    };
    let timings = run_bench(&options, |s| errln!("timing: {s}"))?;
    out!(
        "{}",
        format_report(&timings, rayon::current_num_threads(), &args.scene)
    );
    Ok(())
}
