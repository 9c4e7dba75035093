//! The `fulcrum estimate` reader: CSV bytes → samples → the paper's estimator bank. An error
//! naming a line, or every row used or counted; never a panic, a hang, or a non-finite estimate.
#![no_main]

use fulcrum_estimation::MeasurementLog;
use fulcrum_sim::EstimatorsConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(mut log) = MeasurementLog::from_reader(data) else {
        return;
    };
    let Ok(mut bank) = EstimatorsConfig::default().build() else {
        panic!("the default bank builds");
    };
    let mut rows = 0u64;
    while let Some(row) = log.next_row() {
        let Ok(row) = row else {
            return;
        };
        rows += 1;
        let _ = bank.update(&row.sample);
        for o in bank.outputs() {
            if let Some(f) = o.fulcrum_world {
                assert!(f.coords.iter().all(|v| v.is_finite()), "{} = {f}", o.label);
            }
        }
        for (label, tip) in bank.tips() {
            if let Some(t) = tip {
                assert!(t.coords.iter().all(|v| v.is_finite()), "tip {label} = {t}");
            }
        }
    }
    let stats = bank.stats();
    assert_eq!(
        stats.accepted + stats.invalid,
        rows,
        "every row used or counted"
    );
});
