//! The `fulcrum fit-wall` record reader: CSV bytes → force–deflection samples. An error naming the
//! file (and line), or samples a fit can use: finite, times increasing, between the fewest and
//! the most rows, with motion and force; never a panic or a hang.
#![no_main]

use fulcrum_sim::body_wall::record::{MAX_SAMPLES, MIN_SAMPLES, read_record_from};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let samples = match read_record_from(data, Path::new("fuzz.csv")) {
        Ok(samples) => samples,
        Err(e) => {
            assert!(e.at.starts_with("fuzz.csv"), "{e}");
            assert!(!e.message.is_empty(), "{e:?}");
            return;
        }
    };
    assert!((MIN_SAMPLES..=MAX_SAMPLES).contains(&samples.len()));
    for s in &samples {
        assert!(
            [s.t, s.deflection, s.velocity, s.force]
                .iter()
                .all(|v| v.is_finite()),
            "{s:?}"
        );
    }
    assert!(samples.windows(2).all(|w| w[1].t > w[0].t));
    assert!(samples.iter().any(|s| s.force != 0.0));
});
