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
            realtime: Some(Default::default()),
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
    // It says how it kept its period: the median period is the control period (the loop sleeps
    // and spins to each due time; a loaded machine may make single periods longer, not the
    // median), the order of the quantiles holds, and a miss is counted, never more than a step.
    let r = s.realtime.expect("a paced run reports its period");
    let [p50, p99, max] = r.period_s;
    assert!((0.0008..0.0015).contains(&p50), "{r:?}");
    assert!(p50 <= p99 && p99 <= max, "{r:?}");
    assert!(r.deadline_misses < s.steps, "{r:?}");
    assert!(r.worst_lateness_s >= 0.0 && (r.deadline_misses > 0) == (r.worst_lateness_s > 0.0));
    // An unpaced run has no such report.
    let fast = run_scene(
        &scene,
        &RunOptions {
            duration: Some(0.01),
            realtime: None,
        },
        None,
        |_, _| true,
    )
    .expect("runs");
    assert!(fast.realtime.is_none());
}
