//! The alt-azimuth angles of eq. 7 are singular for an instrument along the frame's polar axis:
//! in the world frame, a vertical instrument, where the paper's wall experiment starts. The
//! default recentring frame must carry the EKF through it.

use fulcrum_estimation::*;
use nalgebra::Point3;

/// The wrist swings along x over the fulcrum, so the instrument passes exactly through vertical
/// (the world pole) twice per period, with small noise-free data.
fn swing(t: f64) -> Point3<f64> {
    Point3::new(0.1 * (std::f64::consts::PI * t).sin(), 0.0, 0.25)
}

fn run(frame: AngleFrame, initial: InitialFulcrum) -> (FulcrumEkf, u64) {
    let f = Point3::new(0.0, 0.0, 0.0);
    let mut ekf = FulcrumEkf::new(EkfParams {
        frame,
        initial_fulcrum: initial,
        ..EkfParams::default()
    })
    .expect("valid");
    let mut rejected = 0;
    for k in 0..8000 {
        let t = k as f64 * 1e-3;
        let p = swing(t);
        if ekf
            .update(&Measurement::new(t, p, f - p).expect("valid"))
            .is_rejected()
        {
            rejected += 1;
        }
        let est = ekf.fulcrum_world().expect("initialised");
        assert!(
            est.coords.iter().all(|v| v.is_finite()),
            "{frame:?}: NaN at step {k}"
        );
        assert!(
            (est - f).norm() < 0.5,
            "{frame:?}: diverged at step {k}: {est}"
        );
    }
    (ekf, rejected)
}

#[test]
fn default_frame_goes_through_the_pole_and_converges() {
    // Start straight below the wrist: the initial guess itself sits on the world pole.
    let (ekf, rejected) = run(
        AngleFrame::default(),
        InitialFulcrum::At(Point3::new(0.0, 0.0, 0.1)),
    );
    assert_eq!(rejected, 0);
    let err = ekf.fulcrum_world().expect("initialised").coords.norm();
    // Noise-free data, 8 s of swinging: the remaining error is the prior's pull along the
    // (weakly excited) depth direction; 1 mm is ample and still fails for a divergent filter.
    assert!(err < 1e-3, "error {err}");
}

#[test]
fn world_frame_rejects_samples_at_the_pole_instead_of_producing_nan() {
    // Eq. 7 literally: at the pole the Jacobian does not exist, the sample is refused and counted.
    let (ekf, rejected) = run(
        AngleFrame::World,
        InitialFulcrum::At(Point3::new(0.0, 0.0, 0.1)),
    );
    // The guess straight below the wrist is exactly on the pole: no update can start from it, so
    // the filter stays where it began, finite, refusing every one of the 7999 later samples.
    // This is why the default frame recentres.
    assert_eq!(rejected, 7999);
    assert_eq!(ekf.fulcrum_world(), Some(Point3::new(0.0, 0.0, 0.1)));
}
