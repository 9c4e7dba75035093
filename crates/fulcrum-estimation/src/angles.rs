//! Altitude–azimuth angles of eq. 5/7 and the measurement frame they are taken in.
//!
//! With `d = f − p` expressed in a frame `m`, eq. 7 reads `α = atan2(d_z, √(d_x² + d_y²))`,
//! `β = atan2(d_y, d_x)`. Both are singular on the frame's polar axis (`d_x = d_y = 0`): in the
//! world frame (z up) that is a vertical instrument, exactly where the paper's wall experiment
//! starts. [`AngleFrame::Recentring`] (the default) keeps the measured direction within a cone
//! around the frame's x axis, so the pole and the ±π cut of β are never approached; re-choosing the
//! frame between two updates is legitimate because the frame only parameterises the measurement,
//! while the filter state stays in the world frame.

use nalgebra::{Matrix2x3, Rotation3, Unit, Vector3};
use std::f64::consts::{PI, TAU};

/// Wraps an angle to `[−π, π)`; an angle already in range is returned unchanged (bit for bit).
pub fn wrap_angle(angle: f64) -> f64 {
    if (-PI..PI).contains(&angle) {
        angle
    } else {
        (angle + PI).rem_euclid(TAU) - PI
    }
}

/// Altitude `α` and azimuth `β` (eq. 7) of a vector given in the angle frame, rad.
///
/// At the pole (`d_x = d_y = 0`) the azimuth is returned as `atan2(0, 0) = 0`, never NaN.
pub fn alt_azimuth(d_frame: &Vector3<f64>) -> (f64, f64) {
    let rho = d_frame.x.hypot(d_frame.y);
    (d_frame.z.atan2(rho), d_frame.y.atan2(d_frame.x))
}

/// Unit direction from altitude and azimuth (eq. 5), in the angle frame.
pub fn direction_from_alt_azimuth(alpha: f64, beta: f64) -> Vector3<f64> {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    Vector3::new(ca * cb, ca * sb, sa)
}

/// Jacobian `∂(α, β)/∂d` of [`alt_azimuth`] at `d_frame`; `None` within `rel_eps` of the pole
/// (`ρ ≤ rel_eps·‖d‖`) or at `d = 0`, where it does not exist.
pub fn alt_azimuth_jacobian(d_frame: &Vector3<f64>, rel_eps: f64) -> Option<Matrix2x3<f64>> {
    let (dx, dy, dz) = (d_frame.x, d_frame.y, d_frame.z);
    let rho2 = dx * dx + dy * dy;
    let n2 = rho2 + dz * dz;
    if !(n2 > 0.0) || rho2 <= rel_eps * rel_eps * n2 {
        return None;
    }
    let rho = rho2.sqrt();
    Some(Matrix2x3::new(
        -dx * dz / (rho * n2),
        -dy * dz / (rho * n2),
        rho / n2,
        -dy / rho2,
        dx / rho2,
        0.0,
    ))
}

/// The frame in which the EKF takes the measured angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AngleFrame {
    /// Eq. 7 literally in the world frame: singular for an instrument along world z. Use it to
    /// compare with other implementations of the paper.
    World,
    /// A fixed frame, given as the rotation taking world vectors into it.
    Fixed {
        /// Rotation from world coordinates into the angle frame.
        frame_from_world: Rotation3<f64>,
    },
    /// A frame whose x axis is re-centred on the measured direction whenever that direction
    /// strays more than `max_deviation` (rad) from it, so `|α|, |β| < max_deviation` always.
    /// (default: 60°, which keeps `cos α ≥ 0.5` and β far from ±π)
    Recentring {
        /// Largest angle between the measured direction and the frame's x axis, rad, in (0, π/2).
        max_deviation: f64,
    },
}

/// Default largest deviation of the recentring frame, degrees: keeps `cos α ≥ 0.5` and β far
/// from ±π.
pub const DEFAULT_MAX_DEVIATION_DEG: f64 = 60.0;

impl Default for AngleFrame {
    fn default() -> Self {
        Self::Recentring {
            max_deviation: DEFAULT_MAX_DEVIATION_DEG.to_radians(),
        }
    }
}

/// A rotation taking `dir_world` onto the frame's +x axis, with the frame's z axis chosen
/// deterministically from the world axis least aligned with the direction.
pub fn frame_centred_on(dir_world: &Unit<Vector3<f64>>) -> Rotation3<f64> {
    let x = dir_world.into_inner();
    let a = x.abs();
    let helper = if a.x <= a.y && a.x <= a.z {
        Vector3::x()
    } else if a.y <= a.z {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let z = (helper - x * x.dot(&helper)).normalize();
    let y = z.cross(&x);
    // Rows are the frame axes in world coordinates: frame_from_world.
    Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_rows(&[
        x.transpose(),
        y.transpose(),
        z.transpose(),
    ]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn wrap_is_in_range_and_identity_inside() {
        assert_eq!(wrap_angle(0.3), 0.3);
        assert!((wrap_angle(PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert!((wrap_angle(-PI - 0.1) - (PI - 0.1)).abs() < 1e-12);
        assert!((wrap_angle(7.0 * TAU + 0.2) - 0.2).abs() < 1e-9);
    }

    #[test]
    fn beta_difference_across_the_cut_is_small() {
        // β just below +π and just above −π: the raw difference is ≈ 2π, the wrapped one ≈ 0.02.
        let a = PI - 0.01;
        let b = -PI + 0.01;
        assert!((wrap_angle(a - b) - (-0.02)).abs() < 1e-12);
        assert!((wrap_angle(b - a) - 0.02).abs() < 1e-12);
    }

    #[test]
    fn pole_gives_no_nan_and_no_jacobian() {
        let d = Vector3::new(0.0, 0.0, -0.25);
        let (a, b) = alt_azimuth(&d);
        assert!((a + PI / 2.0).abs() < 1e-15 && b == 0.0);
        assert!(alt_azimuth_jacobian(&d, 1e-9).is_none());
        assert!(alt_azimuth_jacobian(&Vector3::zeros(), 1e-9).is_none());
    }

    #[test]
    fn centred_frame_maps_direction_to_x() {
        for d in [
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(0.3, -0.2, -0.9),
            Vector3::new(1.0, 0.0, 0.0),
        ] {
            let u = Unit::new_normalize(d);
            let r = frame_centred_on(&u);
            assert!((r * u.into_inner() - Vector3::x()).norm() < 1e-12);
            assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        }
    }

    proptest! {
        #[test]
        fn angles_round_trip(alpha in -1.5f64..1.5, beta in -3.1f64..3.1, r in 0.01f64..2.0) {
            let d = direction_from_alt_azimuth(alpha, beta) * r;
            let (a, b) = alt_azimuth(&d);
            prop_assert!((a - alpha).abs() < 1e-9);
            prop_assert!(wrap_angle(b - beta).abs() < 1e-9);
        }

        #[test]
        fn jacobian_matches_central_differences(
            x in -1.0f64..1.0, y in -1.0f64..1.0, z in -1.0f64..1.0
        ) {
            let d = Vector3::new(x, y, z);
            prop_assume!(x.hypot(y) > 0.05 && d.norm() > 0.1);
            let j = alt_azimuth_jacobian(&d, 1e-9).expect("away from pole");
            let h = 1e-6;
            for k in 0..3 {
                let mut dp = d;
                let mut dm = d;
                dp[k] += h;
                dm[k] -= h;
                let (ap, bp) = alt_azimuth(&dp);
                let (am, bm) = alt_azimuth(&dm);
                let da = (ap - am) / (2.0 * h);
                let db = wrap_angle(bp - bm) / (2.0 * h);
                // Central differences are O(h²) accurate; curvature here is bounded by ~1/ρ³.
                prop_assert!((j[(0, k)] - da).abs() < 1e-5, "dα/dd{k}: {} vs {}", j[(0, k)], da);
                prop_assert!((j[(1, k)] - db).abs() < 1e-5, "dβ/dd{k}: {} vs {}", j[(1, k)], db);
            }
        }
    }
}
