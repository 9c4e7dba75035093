//! Fig. 3c/3d as an integration test: the wrist is held still from 10 s to 13 s while the
//! fulcrum moves 5 cm sideways (over 10.5–12.5 s), σ = 0.2°.
//!
//! `fulcrum experiment moving-fulcrum` (release, 5 seeds) measures, in mm: EKF before 0.07,
//! hold max 8.0, late hold 3.2, recovered at once; Dong10/20/100 late hold 94/47/50, recovered
//! 0.7/0.9/2.6 s after the move ended, i.e. only once the circle resumed at 13 s.

use fulcrum_experiments::{MovingFulcrumParams, run_moving_fulcrum};

#[test]
fn fig3cd_ekf_tracks_the_axis_during_the_hold_dong_waits_for_motion() {
    let params = MovingFulcrumParams {
        seeds: 3,
        ..MovingFulcrumParams::default()
    };
    let r = run_moving_fulcrum(&params, None, &|| {}).expect("runs");
    let hold_after_move = params.hold[1] - params.move_window[1];

    for row in r.rows_of("ekf") {
        // Converged before the hold (measured 0.07 mm; 1 mm is the paper's "accurate").
        assert!(row.before_mean_error_m < 1e-3, "{row:?}");
        // Keeps tracking the instrument axis: the error never reaches the 5 cm displacement.
        assert!(row.hold_max_error_m < 0.05, "{row:?}");
        // ... and is back below 1 cm while the instrument is still held (measured 3 mm).
        assert!(row.late_hold_mean_error_m < 0.01, "{row:?}");
        assert!(row.recovery_time_s < hold_after_move, "{row:?}");
    }
    for d in ["dong10", "dong20", "dong100"] {
        for row in r.rows_of(d) {
            // Has not followed: still (at least) about the full 5 cm off at the end of the hold.
            assert!(row.late_hold_mean_error_m > 0.04, "{row:?}");
            // Recovers only once the wrist moves again (after 13 s), and then does recover.
            assert!(
                row.recovery_time_s > hold_after_move && row.recovery_time_s.is_finite(),
                "{row:?}"
            );
            assert!(row.end_mean_error_m < 0.01, "{row:?}");
        }
    }
}
