//! Same parameters and seed, same numbers: bit for bit, whatever the number of threads.

use fulcrum_experiments::{SweepKind, SweepParams, run_sweep};

#[test]
fn sweeps_repeat_exactly_and_do_not_depend_on_thread_count() {
    let params = SweepParams {
        levels_deg: vec![0.5, 2.0],
        seeds: 3,
        duration: 3.0,
        window_start: 2.5,
        ..SweepParams::paper(SweepKind::Noise)
    };
    let a = run_sweep(&params, None, &|| {}).expect("runs");
    let b = run_sweep(&params, None, &|| {}).expect("runs");
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| run_sweep(&params, None, &|| {}).expect("runs"));
    let bits = |r: &fulcrum_experiments::SweepResult| -> Vec<u64> {
        r.rows
            .iter()
            .flat_map(|row| {
                [
                    row.mean_error_m,
                    row.rms_error_m,
                    row.max_error_m,
                    row.final_error_m,
                ]
            })
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&single));
    // And a different seed gives different numbers (the seed is actually used).
    let c = run_sweep(
        &SweepParams {
            base_seed: params.base_seed + 1,
            ..params.clone()
        },
        None,
        &|| {},
    )
    .expect("runs");
    assert_ne!(bits(&a), bits(&c));
}

#[test]
fn the_haptic_experiment_repeats_exactly_whatever_the_thread_count() {
    use fulcrum_experiments::{HapticParams, run_haptic_wall};
    let params = HapticParams {
        scene: std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes/haptic-wall.toml"),
        tips: vec!["raw".into(), "filtered".into()],
        subjects: 2,
        repetitions: 1,
        ..HapticParams::default()
    };
    let a = run_haptic_wall(&params, None, || ()).expect("runs");
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| run_haptic_wall(&params, None, || ()).expect("runs"));
    // Trials and profiles compared whole, f64 fields by value. The raw and filtered tips stop as
    // unsafe, so no field is NaN (a NaN would never compare equal).
    assert_eq!(a.trials, single.trials);
    assert_eq!(a.profiles, single.profiles);
    let other = run_haptic_wall(
        &HapticParams {
            seed: params.seed + 1,
            ..params.clone()
        },
        None,
        || (),
    )
    .expect("runs");
    assert_ne!(a.trials, other.trials);
}
