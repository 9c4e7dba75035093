//! `fulcrum estimate` (the replay) on a stream the experiments wrote reproduces the estimates
//! the experiment computed, exactly, including over missing samples.

use fulcrum_experiments::trace::xyz;
use fulcrum_experiments::{
    EstimateConfigFile, KinematicSetup, TraceWriter, read_toml, replay_csv, run_kinematic,
};
use fulcrum_sim::estimators::{DongConfig, OrtmaierConfig};
use fulcrum_sim::{DirectionSensor, EstimatorsConfig, IncisionMotion, WristCircle};
use fulcrum_tests::TextCsv;

#[test]
fn replay_of_a_trace_with_dropouts_reproduces_every_estimate_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let estimators = EstimatorsConfig {
        dong: vec![DongConfig::with_buffer(10), DongConfig::with_buffer(100)],
        ortmaier: vec![OrtmaierConfig::default()],
        ..EstimatorsConfig::default()
    };
    let setup = KinematicSetup {
        wrist: WristCircle::default(),
        incision: IncisionMotion::Breathing {
            at: [0.0; 3],
            amplitude: 0.004,
            period: 4.0,
            direction: [0.0, 0.0, 1.0],
        },
        sensor: DirectionSensor {
            noise_std: 0.3f64.to_radians(),
            quantization_step: 0.05f64.to_radians(),
            dropout_probability: 0.02,
        },
        estimators: estimators.clone(),
        duration: 4.0,
        dt: fulcrum_sim::range::TimeStep::of(1e-3),
    };
    let trace_path = dir.path().join("trace.csv");
    let bank = estimators.build().expect("builds");
    let labels: Vec<String> = bank.fulcrum_labels().map(str::to_owned).collect();
    let mut trace =
        TraceWriter::create(&trace_path, labels.iter().map(String::as_str)).expect("creates");
    let outcome = run_kinematic(&setup, 42, &[], 0, Some(&mut trace)).expect("runs");
    drop(trace);
    assert!(
        outcome.invalid_samples > 40,
        "dropouts happened: {}",
        outcome.invalid_samples
    );

    // The config goes through a TOML file as a user would pass it.
    let config_path = dir.path().join("estimators.toml");
    fulcrum_experiments::write_toml(
        &config_path,
        &EstimateConfigFile {
            estimators,
            run: None,
        },
    )
    .expect("writes");
    let config: EstimateConfigFile = read_toml(&config_path).expect("reads");
    let out_path = dir.path().join("estimates.csv");
    let summary = replay_csv(&trace_path, &config.estimators, &out_path).expect("replays");
    assert_eq!(summary.rows, 4001);
    assert_eq!(summary.skipped_rows(), outcome.invalid_samples);
    assert_eq!(summary.used + summary.skipped_rows(), summary.rows);

    let trace = TextCsv::read(&trace_path);
    let replay = TextCsv::read(&out_path);
    assert_eq!(trace.column("t"), replay.column("t"));
    for label in &labels {
        for col in xyz(label) {
            assert_eq!(trace.column(&col), replay.column(&col), "column {col}");
        }
    }
    // The replay also writes the six tip families: raw, filtered, one per fulcrum output.
    for col in xyz("tip_raw").iter().chain(&xyz("tip_ekf+refined")) {
        assert_eq!(replay.column(col).len(), 4001);
    }
}
