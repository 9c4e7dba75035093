//! Fig. 3e–f of the paper as an integration test: simulated subjects slide the tip over the
//! 2000 N/m virtual wall rendered at each of the six tip estimates (Sec. V-D).
//!
//! 3 subjects × 1 repetition (18 trials, ≈ 20 s simulated each) keeps the test at a few seconds
//! in release and well under a minute in the test profile; `fulcrum experiment haptic-wall`
//! runs the paper's 5 × 2.

use fulcrum_experiments::{HapticParams, run_haptic_wall};
use std::path::PathBuf;

fn result() -> fulcrum_experiments::HapticResult {
    let params = HapticParams {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/haptic-wall.toml"),
        subjects: 3,
        repetitions: 1,
        ..HapticParams::default()
    };
    run_haptic_wall(&params, None, || ()).expect("runs")
}

#[test]
fn fig3e_and_fig3f() {
    let r = result();
    let median = |t: &str| r.median_distance(t);
    // Fig. 3e. Raw: orientation noise (0.2° per potentiometer) × 40 cm makes ~1.4 mm of tip
    // noise, amplified into force noise by the wall and by the lever as the instrument tilts;
    // filtered: the 10 Hz filter's lag destabilises the wall as the rendered stiffness at the
    // wrist, k (l/d)², grows with insertion. Both stop as unsafe well before full insertion
    // (≈ 362 mm); every tip through a fulcrum estimate goes further. The 50 mm margin is 5× the
    // spread of a tip's distances across subjects (≈ 10 mm for the fulcrum-based tips).
    let direct = median("raw").max(median("filtered"));
    for t in ["dong", "dong+refined", "ekf", "ekf+refined"] {
        assert!(
            median(t) > direct + 0.05,
            "{t}: {:.1} mm vs raw {:.1} / filtered {:.1}",
            median(t) * 1e3,
            median("raw") * 1e3,
            median("filtered") * 1e3
        );
    }
    for t in ["raw", "filtered"] {
        assert!(
            r.trials
                .iter()
                .filter(|x| x.tip == t)
                .all(|x| x.stop == "unsafe"),
            "{t} stops as unsafe"
        );
    }

    // Fig. 3f. Dong's fulcrum estimate is not on the measured axis; the tip through it is off by
    // the fulcrum's offset × (L − d)/d, which grows as the instrument goes in: the true tip
    // drifts into the wall, systematically — in every paired trial (same subject, same noise),
    // by more than 0.4 mm on average (the paired offset is 0.58–1.29 mm in these three trials and
    // 0.46–1.29 mm over the 5 × 2 of `fulcrum experiment haptic-wall --out out`, column
    // penetration_mean_m of haptic_trials.csv) — and more in the last third of the slide than in
    // the first.
    let pen = |t: &str| -> Vec<f64> {
        r.trials
            .iter()
            .filter(|x| x.tip == t)
            .map(|x| x.penetration_mean_m)
            .collect()
    };
    for (d, refined) in pen("dong").iter().zip(pen("dong+refined")) {
        assert!(d - refined > 0.4e-3, "dong {d} vs refined {refined}");
    }
    let curve = r.penetration_curve("dong");
    let third = |lo: f64, hi: f64| {
        let v: Vec<f64> = curve
            .iter()
            .filter(|(d, _, _)| *d >= lo && *d < hi)
            .map(|(_, m, _)| *m)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (early, late) = (third(0.0, 0.12), third(0.24, 0.36));
    assert!(late > early + 1e-3, "dong: early {early}, late {late}");
    // Refined and EKF tips stay near the wall: the subject aims 2 mm inside and the wall,
    // 5–100× stiffer than the hand at the wrist, holds the tip at 0.4–0.6 mm; 1 mm bounds it.
    for t in ["dong+refined", "ekf", "ekf+refined"] {
        for p in pen(t) {
            assert!(p.abs() < 1e-3, "{t}: mean penetration {p}");
        }
        let c = r.penetration_curve(t);
        let late: Vec<f64> = c
            .iter()
            .filter(|(d, _, _)| (0.24..0.33).contains(d))
            .map(|(_, m, _)| *m)
            .collect();
        assert!(
            late.iter().all(|m| m.abs() < 1.5e-3),
            "{t}: late penetration {late:?}"
        );
    }
}
