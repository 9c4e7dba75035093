//! Instrument axes (lines), the motion gate that decides when a new one is worth storing, and
//! line geometry shared by the least-squares estimators.

use crate::Measurement;
use crate::error::{ParamError, positive};
use nalgebra::{Matrix3, Point3, Unit, Vector3};

/// An instrument axis: the line through the wrist along the measured direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// A point on the line (the wrist), world frame, m.
    pub p_world: Point3<f64>,
    /// Unit direction, world frame.
    pub dir_world: Unit<Vector3<f64>>,
}

impl From<&Measurement> for Axis {
    fn from(m: &Measurement) -> Self {
        Self {
            p_world: *m.p_world(),
            dir_world: *m.dir_world(),
        }
    }
}

impl Axis {
    /// The projector `I − u uᵀ` onto the plane normal to the axis.
    pub fn normal_projector(&self) -> Matrix3<f64> {
        let u = self.dir_world.into_inner();
        Matrix3::identity() - u * u.transpose()
    }

    /// Distance from a point to the line, m.
    pub fn distance_to(&self, x: &Point3<f64>) -> f64 {
        let w = x - self.p_world;
        (w - self.dir_world.into_inner() * w.dot(&self.dir_world)).norm()
    }

    /// Midpoint of the common perpendicular of two lines, or `None` when they are closer to
    /// parallel than `min_sin` (the sine of the angle between them).
    pub fn closest_point_between(&self, other: &Axis, min_sin: f64) -> Option<Point3<f64>> {
        let u1 = self.dir_world.into_inner();
        let u2 = other.dir_world.into_inner();
        let b = u1.dot(&u2);
        let denom = 1.0 - b * b;
        if denom <= min_sin * min_sin {
            return None;
        }
        let w0 = self.p_world - other.p_world;
        let d = u1.dot(&w0);
        let e = u2.dot(&w0);
        let s = (b * e - d) / denom;
        let t = (e - b * d) / denom;
        let q1 = self.p_world + u1 * s;
        let q2 = other.p_world + u2 * t;
        Some(nalgebra::center(&q1, &q2))
    }
}

/// Decides whether the instrument has moved enough since the last stored axis: a new axis is
/// stored when the wrist moved at least `min_translation` **or** the direction turned at least
/// `min_rotation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionGate {
    /// Wrist displacement that counts as motion, m (default: 5 mm).
    pub min_translation: f64,
    /// Direction change that counts as motion, rad (default: acos 0.99 ≈ 8.1°).
    pub min_rotation: f64,
}

impl Default for MotionGate {
    fn default() -> Self {
        Self {
            min_translation: 0.005,
            min_rotation: 0.99f64.acos(),
        }
    }
}

impl MotionGate {
    /// Checks the thresholds.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("gate.min_translation", self.min_translation)?;
        positive("gate.min_rotation", self.min_rotation)
    }

    /// `true` when `axis` differs enough from `last`.
    pub fn has_moved(&self, last: &Axis, axis: &Axis) -> bool {
        (axis.p_world - last.p_world).norm_squared() >= self.min_translation.powi(2)
            || axis.dir_world.dot(&last.dir_world) <= self.min_rotation.cos()
    }
}

/// Eigenvalues of a symmetric 3×3 matrix in ascending order (closed form, Smith 1961).
pub(crate) fn symmetric_eigenvalues(a: &Matrix3<f64>) -> [f64; 3] {
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    if p1 == 0.0 {
        let mut e = [a[(0, 0)], a[(1, 1)], a[(2, 2)]];
        e.sort_by(f64::total_cmp);
        return e;
    }
    let q = a.trace() / 3.0;
    let p2 = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = (a - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let middle = 3.0 * q - largest - smallest;
    [smallest, middle, largest]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn closest_point_of_two_skew_lines() {
        // x axis at z = 0 and y axis at z = 1: the common perpendicular is the z axis from 0 to 1.
        let a = Axis {
            p_world: Point3::new(3.0, 0.0, 0.0),
            dir_world: Vector3::x_axis(),
        };
        let b = Axis {
            p_world: Point3::new(0.0, -2.0, 1.0),
            dir_world: Vector3::y_axis(),
        };
        let c = a.closest_point_between(&b, 1e-6).expect("not parallel");
        assert!((c - Point3::new(0.0, 0.0, 0.5)).norm() < 1e-12);
        assert!(a.closest_point_between(&a, 1e-6).is_none());
    }

    #[test]
    fn gate_thresholds() {
        let g = MotionGate::default();
        let a = Axis {
            p_world: Point3::origin(),
            dir_world: -Vector3::z_axis(),
        };
        let mut b = a;
        b.p_world.x = 0.004;
        assert!(!g.has_moved(&a, &b));
        b.p_world.x = 0.0051;
        assert!(g.has_moved(&a, &b));
        let tilt = |deg: f64| Axis {
            p_world: Point3::origin(),
            dir_world: Unit::new_normalize(Vector3::new(
                deg.to_radians().sin(),
                0.0,
                -deg.to_radians().cos(),
            )),
        };
        assert!(!g.has_moved(&a, &tilt(8.0)));
        assert!(g.has_moved(&a, &tilt(8.2)));
    }

    proptest! {
        #[test]
        fn eigenvalues_match_nalgebra(v in proptest::array::uniform6(-2.0f64..2.0)) {
            let m = Matrix3::new(v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5]);
            let mut reference: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
            reference.sort_by(f64::total_cmp);
            let ours = symmetric_eigenvalues(&m);
            for k in 0..3 {
                // The trigonometric form loses up to √ε relative accuracy near double roots.
                prop_assert!((ours[k] - reference[k]).abs() < 1e-6, "{ours:?} vs {reference:?}");
            }
        }
    }
}
