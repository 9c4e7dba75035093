//! Anisotropy of the lateral wall: a second stiffness scale along one direction of the wall plane.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState, StiffAxis};
use nalgebra::{Matrix3, Unit, Vector3};
use serde::{Deserialize, Serialize};

/// `[body_wall] anisotropy = { axis = [1, 0, 0], ratio = 2 }`: the lateral model is `ratio` times
/// stiffer (below 1: softer) along `axis` (e.g. craniocaudal) than across it (mediolateral),
/// whatever the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnisotropySection {
    /// A direction in the wall plane, world frame (projected ⟂ to the shaft each step).
    pub axis: [f64; 3],
    /// Stiffness along `axis` over the stiffness across it.
    pub ratio: f64,
}

impl AnisotropySection {
    /// Checks the parameters (ratio in [0.01, 100]).
    pub fn validate(&self) -> Result<(), Invalid> {
        let n = Vector3::from(self.axis).norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(Invalid {
                field: "axis",
                value: n,
                requirement: "a finite non-zero vector (this is its length)",
            });
        }
        if !(self.ratio.is_finite() && (0.01..=100.0).contains(&self.ratio)) {
            return Err(Invalid {
                field: "ratio",
                value: self.ratio,
                requirement: "in [0.01, 100]",
            });
        }
        Ok(())
    }

    /// `inner`, anisotropic.
    pub fn build(&self, inner: Box<dyn BodyWall>) -> Anisotropic {
        Anisotropic {
            inner,
            axis_world: Unit::new_normalize(Vector3::from(self.axis)),
            ratio: self.ratio,
        }
    }
}

/// A lateral model seen through the map `S = I + (√r − 1) â âᵀ` (â: the axis projected ⟂ to the
/// shaft): the inner model sees the deflection `S δ` and velocity `S v⊥`, and the force is
/// `S F(S δ)` — the gradient of the inner energy `E(S δ)`, so a conservative model stays
/// conservative, and a linear one becomes `k (I + (r − 1) â âᵀ)`: `r k` along â, `k` across.
/// To the implicit trocar joint it declares the inner model's implicit spring with the same
/// anisotropy ([`StiffAxis`]): the joint's lateral axes are aligned with â and get `r k` and `k`.
/// (An isotropic implicit spring with the difference explicit — stiffening or softening — raised a
/// passive arm's energy by 50 % to 4× at ratio 2 and one substep.)
pub struct Anisotropic {
    inner: Box<dyn BodyWall>,
    axis_world: Unit<Vector3<f64>>,
    ratio: f64,
}

impl Anisotropic {
    /// The map S at this shaft direction (identity if the axis is along the shaft).
    fn map(&self, s: &ShaftState) -> Matrix3<f64> {
        let d = s.dir_world.into_inner();
        let a = self.axis_world.into_inner();
        let a_perp = a - d * a.dot(&d);
        match a_perp.try_normalize(1e-9) {
            Some(a) => Matrix3::identity() + a * a.transpose() * (self.ratio.sqrt() - 1.0),
            None => Matrix3::identity(),
        }
    }

    /// The state the inner model sees.
    fn mapped(&self, s: &ShaftState, m: &Matrix3<f64>) -> ShaftState {
        let delta = s.lateral_offset();
        let v = s.lateral_velocity();
        // S δ − δ is ⟂ to the shaft: shifting the whole axis by it keeps the depth.
        ShaftState {
            wrist_world: s.wrist_world + (m * delta - delta),
            crossing_velocity_world: s.crossing_velocity_world + (m * v - v),
            ..*s
        }
    }
}

impl BodyWall for Anisotropic {
    fn implicit_lateral(&self, dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiff_axis: Some(StiffAxis {
                axis_world: self.axis_world,
                ratio: self.ratio,
            }),
            ..self.inner.implicit_lateral(dt)
        }
    }
    fn wrench(&self, s: &ShaftState, dt: f64) -> BodyWallWrench {
        let m = self.map(s);
        let w = self.inner.wrench(&self.mapped(s, &m), dt);
        BodyWallWrench {
            force_world: m * w.force_world,
            torque_world: w.torque_world,
        }
    }
    fn advance(&mut self, s: &ShaftState, dt: f64) {
        let m = self.map(s);
        let mapped = self.mapped(s, &m);
        self.inner.advance(&mapped, dt);
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let m = self.map(s);
        self.inner.stored_energy(&self.mapped(s, &m))
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::super::{ExponentialStiffening, LinearSpringDamper, StandardLinearSolid};
    use super::*;
    use nalgebra::Point3;
    use proptest::prelude::*;

    /// A shaft along `dir` whose crossing point is `offset` (⟂ to `dir`) from the incision at the
    /// origin, 0.2 m below the wrist, the crossing moving with `v`.
    fn shaft(dir: Vector3<f64>, offset: Vector3<f64>, v: Vector3<f64>) -> ShaftState {
        let dir = Unit::new_normalize(dir);
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: Vector3::zeros(),
            wrist_world: Point3::from(offset) - dir.into_inner() * 0.2,
            dir_world: dir,
            crossing_velocity_world: v,
            angular_velocity_world: Vector3::zeros(),
        }
    }

    const K: f64 = 2000.0;
    const C: f64 = 4.0;

    fn linear() -> Box<dyn BodyWall> {
        Box::new(LinearSpringDamper {
            stiffness: K,
            damping: C,
        })
    }

    /// The inclined shaft of these tests, and the world x axis projected into its wall plane:
    /// x − (x·i) i = (0.64, 0, 0.48), i.e. â = (0.8, 0, 0.6); y is across it.
    const DIR: Vector3<f64> = Vector3::new(0.6, 0.0, -0.8);
    const A_HAT: Vector3<f64> = Vector3::new(0.8, 0.0, 0.6);

    /// `k (I + (r − 1) â âᵀ)` and the damper alike: `r k`, `r c` along the axis projected ⟂ to
    /// the shaft, `k`, `c` across it, on an inclined shaft.
    #[test]
    fn stiffer_by_the_ratio_along_the_axis_and_unchanged_across() {
        let r = 3.0;
        let m = AnisotropySection {
            axis: [2.0, 0.0, 0.0],
            ratio: r,
        }
        .build(linear());
        let y = Vector3::y();
        for (delta, v, expected) in [
            (A_HAT * 0.001, Vector3::zeros(), -A_HAT * (r * K * 0.001)),
            (y * 0.001, Vector3::zeros(), -y * (K * 0.001)),
            (Vector3::zeros(), A_HAT * 0.1, -A_HAT * (r * C * 0.1)),
            (Vector3::zeros(), y * 0.1, -y * (C * 0.1)),
            // Sliding along the shaft is not lateral.
            (Vector3::zeros(), DIR * 0.1, Vector3::zeros()),
        ] {
            let w = m.wrench(&shaft(DIR, delta, v), 1e-3);
            // Rounding: the deflection is recomputed from points 0.2 m away (~1e-17 m).
            assert!(
                (w.force_world - expected).norm() < 1e-10,
                "{w:?} vs {expected:?}"
            );
            assert_eq!(w.torque_world, Vector3::zeros());
        }
        // Below 1: softer along the axis.
        let soft = AnisotropySection {
            axis: [1.0, 0.0, 0.0],
            ratio: 0.25,
        }
        .build(linear());
        let f = soft.wrench(&shaft(DIR, A_HAT * 0.002, Vector3::zeros()), 1e-3);
        assert!((f.force_world + A_HAT * (0.25 * K * 0.002)).norm() < 1e-10);
    }

    /// A nonlinear inner model sees `S δ`, `S = I + (√r − 1) â âᵀ`, and the force is
    /// `S F(S δ)`: along â at `x = δ₀ ln 2 / √r` the exponential wall sees δ₀ ln 2, where its
    /// force is `k δ₀`, so `|F| = √r k δ₀`, and the energy is its `k δ₀² (1 − ln 2)`. The force
    /// stays the gradient of the energy (central differences, h = 1e-8 m: truncation
    /// ~(h/δ₀)², rounding ~1e-8 relative).
    #[test]
    fn a_nonlinear_model_is_mapped_and_stays_conservative() {
        let (k, l, r) = (3000.0, 0.004, 4.0);
        let m = AnisotropySection {
            axis: [1.0, 0.0, 0.0],
            ratio: r,
        }
        .build(Box::new(ExponentialStiffening {
            stiffness: k,
            length: l,
            damping: 0.0,
        }));
        let x = l * 2f64.ln() / r.sqrt();
        let s = shaft(DIR, A_HAT * x, Vector3::zeros());
        let f = m.wrench(&s, 1e-3).force_world;
        assert!(
            (f + A_HAT * (r.sqrt() * k * l)).norm() < 1e-10 * k * l,
            "{f:?}"
        );
        let e = m.stored_energy(&s);
        let expected = k * l * l * (1.0 - 2f64.ln());
        assert!((e - expected).abs() < 1e-10 * expected, "{e}");
        let d = A_HAT * 0.003 + Vector3::y() * 0.002;
        let energy = |d: Vector3<f64>| m.stored_energy(&shaft(DIR, d, Vector3::zeros()));
        let f = m.wrench(&shaft(DIR, d, Vector3::zeros()), 1e-3).force_world;
        let h = 1e-8;
        for a in [A_HAT, Vector3::y()] {
            let de = (energy(d + a * h) - energy(d - a * h)) / (2.0 * h);
            assert!(
                (de + f.dot(&a)).abs() < 1e-6 * f.norm(),
                "{de} vs {}",
                f.dot(&a)
            );
        }
    }

    /// The declared implicit spring is the inner one with the axis and ratio; its force is the
    /// wrench (a linear inner model is all implicit), and its `K = k (I + (r − 1) â âᵀ)` is the
    /// wrench's Jacobian in δ on the inclined shaft (central differences on a linear map).
    #[test]
    fn implicit_lateral_is_the_anisotropic_tangent() {
        let r = 2.5;
        let m = AnisotropySection {
            axis: [1.0, 0.0, 0.0],
            ratio: r,
        }
        .build(linear());
        let i = m.implicit_lateral(1e-3);
        assert_eq!((i.stiffness, i.damping), (K, C));
        let axis = i.stiff_axis.expect("an axis");
        assert!((axis.ratio - r).abs() < 1e-15);
        let s = shaft(
            DIR,
            A_HAT * 0.001 - Vector3::y() * 0.002,
            Vector3::new(0.05, 0.02, 0.1),
        );
        assert!((i.force(&s) - m.wrench(&s, 1e-3).force_world).norm() < 1e-10);
        let d = A_HAT * 0.001 + Vector3::y() * 0.0005;
        let f = |d: Vector3<f64>| m.wrench(&shaft(DIR, d, Vector3::zeros()), 1e-3).force_world;
        let h = 1e-6;
        for a in [A_HAT, Vector3::y()] {
            let column = -(f(d + a * h) - f(d - a * h)) / (2.0 * h);
            let expected = a * K + A_HAT * ((r - 1.0) * K * A_HAT.dot(&a));
            assert!(
                (column - expected).norm() < 1e-6,
                "{column:?} vs {expected:?}"
            );
        }
    }

    /// State goes through the map: a standard linear solid stepped along â responds with
    /// `r (k∞ + k₁) x` at once (inner sees √r x and √r v; the step is a ramp over h = 10 µs,
    /// short by h/(2τ) = 2.5e-5 relative on the Maxwell arm), and `reset` relaxes it (no force
    /// at rest, and the same step gives the same response again).
    #[test]
    fn advance_and_reset_reach_the_inner_model() {
        let (k_inf, k1, tau, r) = (500.0, 1500.0, 0.2, 2.0);
        let mut m = AnisotropySection {
            axis: [1.0, 0.0, 0.0],
            ratio: r,
        }
        .build(Box::new(StandardLinearSolid::new(k_inf, k1, tau)));
        let (x, h) = (0.001, 1e-5);
        let held = shaft(DIR, A_HAT * x, Vector3::zeros());
        let still = shaft(DIR, Vector3::zeros(), Vector3::zeros());
        for _ in 0..2 {
            m.advance(&shaft(DIR, A_HAT * x, A_HAT * (x / h)), h);
            let f = m.wrench(&held, 0.0).force_world;
            let expected = r * (k_inf + k1) * x;
            assert!(
                (f + A_HAT * expected).norm() < h / tau * r * k1 * x,
                "{f:?} vs {expected}"
            );
            m.reset();
            assert_eq!(m.wrench(&still, 0.0).force_world, Vector3::zeros());
        }
    }

    proptest! {
        /// Whatever the axis, the ratio (in its range) and the deflection, a linear wall stays
        /// passive and closed-form: `F·δ = −k (|δ|² + (r − 1) (â·δ)²) < 0`, â the axis in the
        /// wall plane (a vertical shaft: the axis's xy part); ratio 1 is the inner model.
        #[test]
        fn the_force_opposes_the_deflection(
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
            log_r in -2.0f64..2.0, dx in -0.01f64..0.01, dy in -0.01f64..0.01,
        ) {
            let a_plane = Vector3::new(ax, ay, 0.0);
            prop_assume!(a_plane.norm() > 1e-3);
            let r = 10f64.powf(log_r);
            let a = AnisotropySection { axis: [ax, ay, az], ratio: r };
            prop_assert_eq!(a.validate(), Ok(()));
            let m = a.build(linear());
            let d = Vector3::new(dx, dy, 0.0);
            let s = shaft(-Vector3::z(), d, Vector3::zeros());
            let f = m.wrench(&s, 1e-3).force_world;
            let along = d.dot(&a_plane.normalize());
            let expected = -K * (d.norm_squared() + (r - 1.0) * along * along);
            prop_assert!(f.dot(&d) <= 0.0);
            prop_assert!((f.dot(&d) - expected).abs() <= 1e-9 * (1e-12 + expected.abs()));
            let iso = AnisotropySection { axis: [ax, ay, az], ratio: 1.0 }.build(linear());
            prop_assert!((iso.wrench(&s, 1e-3).force_world + d * K).norm() <= 1e-10);
        }
    }
}
