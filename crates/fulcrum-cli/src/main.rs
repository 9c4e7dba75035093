//! `fulcrum`: the paper's experiments, physics scenes, sweeps and the estimators over recorded
//! streams, headless. One module per command (`cmd/`).

/// `println!` that never panics: with stdout closed or full (`fulcrum run … | head -1`, a full
/// disk), the text is lost, not the run — its files are written all the same.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// `errln!` that never panics: with stderr closed, an error's exit code stays 1, not a panic's.
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// `print!` that never panics (see `outln!`).
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

mod cmd;
mod util;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "fulcrum",
    version,
    about = "Fulcrum and tip estimation for robotic MIS: experiments and replay"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one of the paper's experiments (Fig. 3a-f).
    Experiment(cmd::experiment::ExperimentArgs),
    /// Run the estimators over a recorded measurement stream (CSV) and write their estimates.
    Estimate(cmd::estimate::EstimateArgs),
    /// Run a scene headless: the physics world with the estimators in the loop.
    Run(cmd::run::RunArgs),
    /// Validate a scene (and its URDF) without running it.
    CheckScene(cmd::check_scene::CheckSceneArgs),
    /// Run one scene over a grid of parameters × seeds, in parallel, into one tidy CSV.
    Sweep(cmd::sweep::SweepArgs),
    /// Join the CSVs of a sweep's shards into the file one machine would have written.
    SweepMerge(cmd::sweep::SweepMergeArgs),
    /// Run every scene with `[[expect]]` tables under PATHS in parallel and check them: a
    /// verdict table, JUnit XML and Markdown reports, baselines (exit 3 when one fails).
    Test(cmd::test::TestArgs),
    /// Join the JUnit reports of `fulcrum test --shard K/N` (every K) into one report (exit 3
    /// when an expectation failed in any shard).
    TestMerge(cmd::test::TestMergeArgs),
    /// Drive the instrument through a prescribed lateral deflection (ramp-hold, sine, steps)
    /// against the scene's body wall and record the force: a virtual bench test (CSV, plot).
    ProbeWall(cmd::probe_wall::ProbeWallArgs),
    /// Fit body-wall models (linear, exponential, standard linear solid, Hunt–Crossley, QLV) to
    /// a force–deflection record: parameters with standard errors, RMS, AIC/BIC, TOML, plot.
    FitWall(cmd::fit_wall::FitWallArgs),
    /// The performance report: estimator steps, a physics step, real-time factors, sweep
    /// throughput (median and spread of repeated rounds; run it with --release).
    Bench(cmd::bench::BenchArgs),
    /// Draw a figure from a tidy CSV: one line of a column against another per value of a
    /// third, on the rows `--where` keeps (a study's table).
    Plot(cmd::plot::PlotArgs),
}

/// Exit codes: 0 success (every expectation passed); 1 an error (a bad input, a file that
/// cannot be read or written, a diverged simulation); 2 a usage error (unknown flag, missing
/// argument); 3 an expectation failed or regressed against its baseline
/// ([`util::EXIT_EXPECTATION_FAILED`]); 4 interrupted before the expectations could be checked
/// ([`util::EXIT_INTERRUPTED`]). A Rust panic would exit 101: that is a bug.
fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Experiment(a) => cmd::experiment::experiment(a),
        Command::Estimate(a) => cmd::estimate::estimate(a),
        Command::Run(a) => cmd::run::run(a),
        Command::CheckScene(a) => cmd::check_scene::check_scene(a),
        Command::Sweep(a) => cmd::sweep::sweep(a),
        Command::SweepMerge(a) => cmd::sweep::sweep_merge(a),
        Command::Bench(a) => cmd::bench::bench(a),
        Command::Test(a) => cmd::test::test(a),
        Command::TestMerge(a) => cmd::test::test_merge(a),
        Command::ProbeWall(a) => cmd::probe_wall::probe(a),
        Command::FitWall(a) => cmd::fit_wall::fit_wall(a),
        Command::Plot(a) => cmd::plot::plot(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<util::Verdict>() {
            // The run worked; its numbers did not pass (or could not be checked).
            Some(v) => {
                errln!("{v}");
                std::process::ExitCode::from(v.code)
            }
            None => {
                // The whole chain on one line: file, then field, then what is wrong.
                errln!("error: {e:#}");
                std::process::ExitCode::FAILURE
            }
        },
    }
}
