//! The `fulcrum fit-wall` record reader: CSV bytes → samples → one linear fit. An error naming
//! the record (and line), or samples that are finite with times increasing, and a fit that is
//! either reported with finite statistics and a valid model or refused; never a panic or a hang.
#![no_main]

use fulcrum_experiments::fit::{Candidate, fit, read_record_from};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(samples) = read_record_from(data, Path::new("fuzz.csv")) else {
        return;
    };
    assert!(samples.len() >= fulcrum_experiments::fit::MIN_SAMPLES);
    for w in samples.windows(2) {
        assert!(w[1].t > w[0].t, "times increase");
    }
    for s in &samples {
        assert!(
            [s.t, s.deflection, s.velocity, s.force]
                .iter()
                .all(|v| v.is_finite()),
            "{s:?}"
        );
    }
    // The cheapest model only (a fuzz input must finish in milliseconds).
    if samples.len() <= 2000
        && let Ok(linear) = Candidate::parse("linear")
        && let Ok(f) = fit(linear, &samples)
    {
        assert!(f.rms.is_finite() && f.aic.is_finite(), "{f:?}");
        assert!(f.params.iter().all(|p| p.is_finite()), "{f:?}");
    }
});
