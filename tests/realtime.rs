//! `fulcrum run --realtime` paces the loop to the wall clock: never faster than real time.

use fulcrum_experiments::{RunOptions, run_scene};
use std::path::PathBuf;

#[test]
fn a_realtime_run_takes_at_least_its_simulated_time() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/circle.toml");
    let s = run_scene(
        &scene,
        &RunOptions {
            duration: Some(0.3),
            realtime: true,
        },
        None,
        |_, _| true,
    )
    .expect("runs");
    assert_eq!(s.steps, 300);
    // Paced: the loop sleeps until each step's due time, so it cannot run ahead of the clock
    // (a loaded machine only makes it slower, which this bound allows).
    assert!(s.wall_clock >= 0.3, "{} s", s.wall_clock);
    assert!(s.real_time_factor() <= 1.0, "{}", s.real_time_factor());
}
