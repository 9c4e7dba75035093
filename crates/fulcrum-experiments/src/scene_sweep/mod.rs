//! `fulcrum sweep`: one scene over a grid of parameters × seeds, headless and in parallel, into
//! one tidy CSV; `--shard K/N` runs a disjoint part of the same sweep on another machine and
//! [`merge_shards`] joins the parts into the file one machine would have written.
//!
//! A parameter is a dotted path into the scene as written in TOML (`body_wall.lateral.stiffness`,
//! `sensors.wrist_noise_std_deg`, `estimators.dong.0.buffer_len`, `virtual_wall.tip`). Every
//! point of the grid is built — path, type, range, and the world with its URDF — before anything
//! runs, so a typo fails in milliseconds with the path and the value in the message.
//!
//! Runs are numbered `point · seeds + seed_index`. Seed `k` is the same for every point (paired
//! comparisons: the same sensor noise at every setting), derived from the scene's seed. Finished
//! runs are appended to `<name>.partial.csv` as they end; at the end the rows are sorted by run
//! and written to `<name>.csv` (or `<name>-shard-K-of-N.csv`). `resume` keeps the finished runs
//! of an interrupted sweep and runs only the rest.

mod plan;
mod report;
mod run;
mod shards;
mod spec;

pub use plan::*;
pub use report::*;
pub use run::*;
pub use shards::*;
pub use spec::*;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_runs() {
        let shards: Vec<Shard> = (1..=4).map(|index| Shard { index, count: 4 }).collect();
        for run in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.owns(run)).count(), 1);
        }
    }
}
