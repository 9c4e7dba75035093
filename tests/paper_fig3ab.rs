//! Fig. 3a and 3b of the paper as integration tests: real sweeps over the kinematic simulation.
//!
//! Setup (Sec. V-A): the wrist on a 15 cm circle 25 cm above the fulcrum, 2 s per revolution,
//! 1 ms steps, exact wrist position. Errors are the mean distance to the true fulcrum over the
//! last 2 s of a 6 s run (every buffer is full after 2.1 s), averaged over 4 seeds.
//! The figures the tolerances come from: `fulcrum experiment noise --seeds 10` (release) gives,
//! in mm, at σ = 1°: EKF 0.25 ± 0.11, Dong10 37 ± 3, Dong20 12 ± 2, Dong100 2.4 ± 1.2; at 5°:
//! EKF 0.9 ± 0.4, Dong10 261, Dong20 260, Dong100 232 ± 1.4.

use fulcrum_experiments::{SweepKind, SweepParams, SweepResult, run_sweep};

const DONGS: [&str; 3] = ["dong10", "dong20", "dong100"];

fn sweep(kind: SweepKind, levels: &[f64]) -> SweepResult {
    let params = SweepParams {
        levels_deg: levels.to_vec(),
        seeds: 4,
        ..SweepParams::paper(kind)
    };
    run_sweep(&params, None, &|| {}).expect("sweep runs")
}

fn mean(r: &SweepResult, estimator: &str, level: f64) -> f64 {
    r.stat(estimator, level).expect("stat").mean_error_m
}

#[test]
fn fig3a_and_fig3b() {
    let noise_levels = [0.5, 1.0, 2.0, 3.0, 5.0];
    let noise = sweep(SweepKind::Noise, &noise_levels);

    // The EKF is more robust than Dong at every buffer size. Measured margins are ≥ 6× at every
    // level; 3× leaves room for seed-to-seed spread (std ≈ 40 % of the EKF's mean).
    for &l in &noise_levels {
        let ekf = mean(&noise, "ekf", l);
        for d in DONGS {
            let dong = mean(&noise, d, l);
            assert!(3.0 * ekf < dong, "σ = {l}°: ekf {ekf} vs {d} {dong}");
        }
    }
    // The EKF stays within a few millimetres even at 5° (measured 0.9 ± 0.4 mm).
    assert!(mean(&noise, "ekf", 5.0) < 5e-3);

    // Dong's error grows with the noise, for every n.
    for d in DONGS {
        for w in noise_levels.windows(2) {
            assert!(
                mean(&noise, d, w[0]) < mean(&noise, d, w[1]),
                "{d}: error at {}° not below error at {}°",
                w[0],
                w[1]
            );
        }
    }

    // A larger buffer holds out over a wider noise range (measured 37 > 12 > 2.4 mm at 1°).
    for l in [1.0, 2.0] {
        let e: Vec<f64> = DONGS.iter().map(|d| mean(&noise, d, l)).collect();
        assert!(e[0] > e[1] && e[1] > e[2], "σ = {l}°: {e:?}");
    }

    // At high noise Dong converges to a systematic error of the wrist's distance: the lines'
    // least-squares point is pulled back to the wrist positions (Fig. 1). The wrist is 0.261 m
    // from the fulcrum, the circle's centre 0.25 m; 0.235–0.275 m brackets both.
    for d in ["dong10", "dong20"] {
        let e = mean(&noise, d, 5.0);
        assert!((0.235..0.275).contains(&e), "{d} at 5°: {e}");
    }
    assert!(mean(&noise, "dong100", 5.0) > 0.15);

    // Fig. 3b: under quantization the EKF still beats Dong, by less. Quantized gimbal angles
    // (`fulcrum experiment quantization --seeds 10`, mm) at steps 0.4/0.8/1.2/1.6/2.0°:
    // EKF 0.17/0.45/0.74/2.4/2.1, Dong100 0.25/0.60/0.96/2.1/1.7, Dong20 0.94/1.8/4.0/2.7/2.9.
    // 8 seeds: the per-level std of the mean is then ≤ 0.1 mm for Dong100.
    let q_levels = [0.4, 0.8, 1.2, 1.6, 2.0];
    let quant = SweepParams {
        levels_deg: q_levels.to_vec(),
        seeds: 8,
        ..SweepParams::paper(SweepKind::Quantization)
    };
    let quant = run_sweep(&quant, None, &|| {}).expect("sweep runs");
    for &l in &q_levels {
        let ekf = mean(&quant, "ekf", l);
        for d in ["dong10", "dong20"] {
            assert!(ekf < mean(&quant, d, l), "step {l}°: ekf {ekf} vs {d}");
        }
        let dong100 = mean(&quant, "dong100", l);
        if l <= 1.2 {
            assert!(ekf < dong100, "step {l}°: ekf {ekf} vs dong100 {dong100}");
        } else {
            // From 1.6° on the quantization grid biases the data itself (the error is the same
            // for every seed, i.e. every start phase): the EKF and Dong100 share that bias and
            // stay within a factor 2 of each other; neither wins by much.
            assert!(
                ekf < 2.0 * dong100 && dong100 < 2.0 * ekf,
                "step {l}°: {ekf} vs {dong100}"
            );
        }
    }
    // "By less": the margin over Dong100 is far smaller than under Gaussian noise of similar
    // magnitude (σ = 0.5–2°: measured 7–24× against ≈ 1–1.3× under quantization).
    let avg = |r: &SweepResult, e: &str, levels: &[f64]| {
        levels.iter().map(|&l| mean(r, e, l)).sum::<f64>() / levels.len() as f64
    };
    let q_ratio = avg(&quant, "dong100", &q_levels[..3]) / avg(&quant, "ekf", &q_levels[..3]);
    let n_ratio =
        avg(&noise, "dong100", &noise_levels[..3]) / avg(&noise, "ekf", &noise_levels[..3]);
    assert!(
        q_ratio > 1.0 && q_ratio < n_ratio,
        "quantization margin {q_ratio} vs noise margin {n_ratio}"
    );
}
