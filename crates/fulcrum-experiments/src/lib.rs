//! # fulcrum-experiments
//!
//! The paper's simulation experiments (Sec. V-A to V-C), runnable from the `fulcrum` binary and
//! callable from tests without a subprocess:
//!
//! - [`run_sweep`] with [`SweepKind::Noise`] (Fig. 3a) or [`SweepKind::Quantization`] (Fig. 3b);
//! - [`run_moving_fulcrum`] (Fig. 3c/3d);
//! - [`replay_csv`]: the estimators over a recorded stream (`fulcrum estimate`).
//!
//! Runs are seeded per run from a base seed ([`run_seed`]) and executed in parallel with rayon;
//! the results do not depend on the number of threads.

pub mod bench;
mod error;
pub mod expect;
mod fingerprint;
pub mod fit;
pub mod fit_report;
pub mod haptic;
pub mod kinematic;
pub mod moving;
pub mod observers;
pub mod output;
pub mod plot;
pub mod probe;
pub mod replay;
pub mod run_report;
pub mod scenario_checks;
pub mod scene_run;
pub mod scene_sweep;
pub mod spin_pool;
pub mod stats;
pub mod summary;
pub mod sweep;
pub mod table_plot;
pub mod task;
pub mod trace;
pub mod writers;

pub use error::ExperimentError;
pub use haptic::{HapticParams, HapticResult, run_haptic_wall};
pub use kinematic::{KinematicSetup, RunOutcome, Window, run_kinematic};
pub use moving::{MovingFulcrumParams, MovingResult, run_moving_fulcrum};
pub use output::{OutputOptions, Traces};
pub use replay::{
    EstimateConfigFile, Refused, Replay, ReplaySummary, Skipped, read_toml, replay_csv, write_toml,
};
pub use scene_run::{
    HandOutcome, PreparedRun, RunOptions, RunOutputs, RunSummary, SummaryWindow,
    prepare_scene_read, run_scene, run_scene_read, run_scene_value,
};
pub use scene_sweep::{
    Shard, SweepPlan, SweepRun, SweepSpec, SweptParameter, merge_shards, plan_sweep,
    plot_sweep_cells, run_scene_sweep, summarise_sweep,
};
pub use stats::run_seed;
pub use sweep::{SweepKind, SweepParams, SweepResult, run_sweep};
pub use trace::{RowWriter, TraceWriter};
