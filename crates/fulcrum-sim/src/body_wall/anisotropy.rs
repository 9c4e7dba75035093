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
