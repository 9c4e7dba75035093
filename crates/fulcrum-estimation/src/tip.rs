//! Instrument tip estimates (eq. 12 and Sec. V-D).

use nalgebra::{Point3, Unit, Vector3};

/// The tip `p + l·i` along a direction.
pub fn tip_along(
    p_world: &Point3<f64>,
    dir_world: &Unit<Vector3<f64>>,
    length: f64,
) -> Point3<f64> {
    p_world + dir_world.into_inner() * length
}

/// The tip through a fulcrum estimate, eq. 12: `t = p + l (f − p)/‖f − p‖`; `None` when the
/// fulcrum estimate sits on the wrist.
pub fn tip_through_fulcrum(
    p_world: &Point3<f64>,
    f_world: &Point3<f64>,
    length: f64,
) -> Option<Point3<f64>> {
    let dir = Unit::try_new(f_world - p_world, 1e-9)?;
    Some(tip_along(p_world, &dir, length))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tip_through_a_fulcrum_on_the_axis_is_the_tip() {
        let p = Point3::new(0.0, 0.0, 0.3);
        let f = Point3::new(0.0, 0.03, 0.26);
        let t = tip_through_fulcrum(&p, &f, 0.4).expect("not degenerate");
        assert!((t - Point3::new(0.0, 0.24, -0.02)).norm() < 1e-12);
        assert!(tip_through_fulcrum(&p, &p, 0.4).is_none());
    }
}
