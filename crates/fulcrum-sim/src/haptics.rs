//! The haptic virtual wall of Sec. V-D: a plane below the incision, rendered at the *estimated*
//! tip by the actuated joints of a passive-wrist arm. The robot cannot push the tip directly: it
//! pushes the wrist, and the instrument passes the force on through the lever about the fulcrum.
//!
//! With the fulcrum `f`, the wrist `p`, the axis `u = (f − p)/d` (`d = |f − p|`) and the tip
//! `l = L − d` beyond the fulcrum, a force `F` at the tip is matched at the wrist by
//!
//! ```text
//! F_wrist = (F·u) u − (l / d) (F − (F·u) u)
//! ```
//!
//! (axial part unchanged, lateral part reversed and scaled so that the moment about the fulcrum
//! is the same). The wall stiffness felt at the wrist, `k (l/d)²` laterally, grows as the
//! instrument goes deeper: the fulcrum effect that makes the wall hard to render.

use crate::error::{Fields, SceneError};
use crate::range::{NonNegative, Positive};
use fulcrum_estimation::{EstimatorBank, TipSelector};
use nalgebra::{Matrix3, Point3, Unit, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `[virtual_wall]`: a plane below the incision, rendered at one of the six tip estimates
/// through the lever about a fulcrum estimate (Sec. V-D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirtualWallSection {
    /// Depth of the plane below the incision (at t = 0) along the normal, m (default: 0.075).
    #[serde(default = "default_wall_depth")]
    pub depth_below_incision: Positive,
    /// Normal of the plane, out of the forbidden side, world frame (default: [0, 0, 1]).
    #[serde(default = "default_wall_normal")]
    pub normal: [f64; 3],
    /// N/m (default: 2000, as in the paper).
    #[serde(default = "default_wall_stiffness")]
    pub stiffness: NonNegative,
    /// N·s/m on the estimated penetration rate (default: 0).
    #[serde(default)]
    pub damping: NonNegative,
    /// The tip estimate the wall is rendered at: `raw`, `filtered`, or an estimator label
    /// (`dong`, `dong+refined`, `ekf`, `ekf+refined`, …; default: `ekf+refined`).
    #[serde(default = "default_wall_tip")]
    pub tip: String,
    /// The fulcrum estimate the lever is computed about (default: `ekf+refined`). The same for
    /// every tip, so that the tips are compared on the tip alone.
    #[serde(default = "default_wall_tip")]
    pub lever_fulcrum: String,
    /// Shortest lever arm (wrist to fulcrum) rendered, m (default: 0.02).
    #[serde(default = "default_min_lever")]
    pub min_lever_arm: Positive,
}

fn default_wall_depth() -> Positive {
    Positive::of(0.075)
}
fn default_wall_normal() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
pub(crate) fn default_wall_stiffness() -> NonNegative {
    NonNegative::of(2000.0)
}
pub(crate) fn default_wall_tip() -> String {
    "ekf+refined".into()
}
pub(crate) fn default_min_lever() -> Positive {
    Positive::of(0.02)
}

impl Default for VirtualWallSection {
    fn default() -> Self {
        Self {
            depth_below_incision: default_wall_depth(),
            normal: default_wall_normal(),
            stiffness: default_wall_stiffness(),
            damping: NonNegative::default(),
            tip: default_wall_tip(),
            lever_fulcrum: default_wall_tip(),
            min_lever_arm: default_min_lever(),
        }
    }
}

impl WallRenderer {
    /// Where it is rendered.
    pub fn render_at(&self) -> &RenderAt {
        &self.at
    }
}

impl VirtualWallSection {
    /// Checks every value (`virtual_wall.…`).
    pub fn validate(&self, f: &Fields<'_>) -> Result<(), SceneError> {
        let n = Vector3::from(self.normal);
        if !(n.norm() > 0.0) || !n.iter().all(|v| v.is_finite()) {
            return Err(f.bad("virtual_wall.normal", n.norm(), "a finite non-zero vector"));
        }
        Ok(())
    }
}

/// A plane the tip must not cross, pushed back with a spring (and an optional damper).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualWall {
    /// A point of the plane, world frame, m.
    pub point_world: Point3<f64>,
    /// Unit normal, pointing out of the forbidden side.
    pub normal_world: Unit<Vector3<f64>>,
    /// N/m.
    pub stiffness: f64,
    /// N·s/m, on the rate of penetration.
    pub damping: f64,
}

impl VirtualWall {
    /// Penetration of `tip_world` into the wall, m: positive on the forbidden side.
    pub fn penetration(&self, tip_world: &Point3<f64>) -> f64 {
        (self.point_world - tip_world).dot(&self.normal_world)
    }

    /// Force of the wall on the tip for a penetration `depth` (m) growing at `rate` (m/s):
    /// `(k·depth + b·rate)·n` while the tip is inside, never pulling (zero outside, and the
    /// damper cannot make the force negative).
    pub fn tip_force(&self, depth: f64, rate: f64) -> Vector3<f64> {
        if !(depth > 0.0) {
            return Vector3::zeros();
        }
        let magnitude = (self.stiffness * depth + self.damping * rate).max(0.0);
        self.normal_world.into_inner() * magnitude
    }
}

/// The wrist force equivalent to `tip_force_world` at the tip of an instrument of `length` m
/// held at `wrist_world` and passing through `fulcrum_world` (the lever of the module docs).
/// `None` when the fulcrum is closer than `min_lever_arm` to the wrist (the lever ratio would
/// blow up) or the inputs are not finite.
pub fn wrist_force_through_lever(
    tip_force_world: &Vector3<f64>,
    wrist_world: &Point3<f64>,
    fulcrum_world: &Point3<f64>,
    length: f64,
    min_lever_arm: f64,
) -> Option<Vector3<f64>> {
    let arm = fulcrum_world - wrist_world;
    let d = arm.norm();
    if !(d >= min_lever_arm) || !tip_force_world.iter().all(|v| v.is_finite()) {
        return None;
    }
    let u = arm / d;
    let axial = u * tip_force_world.dot(&u);
    let lateral = tip_force_world - axial;
    Some(axial - lateral * ((length - d) / d))
}

/// Joint torques that make the actuated joints exert `force_world` at the wrist point on top of
/// `bias` (e.g. gravity compensation): `τ = Jᵀ F + bias`, each clamped to `±limits[c]`. Returns
/// the torques and whether any was clamped.
pub fn joint_torques(
    wrist_jacobian: &Matrix3<f64>,
    force_world: &Vector3<f64>,
    bias: &[f64; 3],
    limits: &[f64],
) -> ([f64; 3], bool) {
    let tau = wrist_jacobian.transpose() * force_world;
    let mut out = [0.0; 3];
    let mut clamped = false;
    for c in 0..3 {
        let lim = limits.get(c).copied().unwrap_or(f64::INFINITY);
        let want = tau[c] + bias[c];
        out[c] = want.clamp(-lim, lim);
        clamped |= out[c] != want;
    }
    (out, clamped)
}

/// The virtual wall in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallReport {
    /// Penetration of the true tip after the step, m (positive inside the wall).
    pub true_penetration: f64,
    /// Penetration of the tip estimate the wall was rendered at, m (`None` before it exists).
    pub estimated_penetration: Option<f64>,
    /// Force rendered on the (estimated) tip, N.
    pub tip_force_world: Vector3<f64>,
    /// The same through the lever: the force the actuated joints exert at the wrist, N.
    pub haptic_force_world: Vector3<f64>,
}

/// Where a virtual fixture is rendered: at one tip estimate of the bank, through the lever about
/// one fulcrum estimate (the same for the plane wall and for every `[[fixtures]]` table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderAt {
    tip: TipSelector,
    lever: usize,
    min_lever_arm: f64,
}

impl RenderAt {
    /// The tip labelled `tip` and the fulcrum labelled `lever_fulcrum` of `bank`; an unknown
    /// label is an error naming `scene_path` and the field (`section.tip`,
    /// `section.lever_fulcrum`).
    pub fn resolve(
        tip: &str,
        lever_fulcrum: &str,
        min_lever_arm: f64,
        bank: &EstimatorBank,
        scene_path: &Path,
        section: &str,
    ) -> Result<Self, SceneError> {
        let unknown = |field: &str, value: &str| SceneError::Invalid {
            path: scene_path.to_owned(),
            field: format!("{section}.{field}"),
            value: format!("{value:?}"),
            requirement: "a tip label of the estimator bank (raw, filtered, or an estimator's label, e.g. ekf+refined)",
        };
        let tip = bank.tip_selector(tip).ok_or_else(|| unknown("tip", tip))?;
        let lever = bank
            .outputs()
            .iter()
            .position(|o| o.label == lever_fulcrum)
            .ok_or_else(|| unknown("lever_fulcrum", lever_fulcrum))?;
        Ok(Self {
            tip,
            lever,
            min_lever_arm,
        })
    }

    /// The tip estimate the fixture is rendered at (`None` before it exists).
    pub fn tip(&self, bank: &EstimatorBank) -> Option<Point3<f64>> {
        bank.tip(self.tip)
    }

    /// The fulcrum estimate of the lever (`None` before it exists).
    pub fn fulcrum(&self, bank: &EstimatorBank) -> Option<Point3<f64>> {
        bank.outputs()[self.lever].fulcrum_world
    }

    /// `tip_force_world` acting `length` m from the wrist `wrist_meas_world` along the
    /// instrument (at the tip of an instrument that long; at a point of its shaft), passed to the
    /// wrist through the lever about the selected fulcrum estimate (zero while there is none, or
    /// the lever is shorter than the shortest rendered).
    pub fn wrist_force(
        &self,
        bank: &EstimatorBank,
        tip_force_world: &Vector3<f64>,
        wrist_meas_world: &Point3<f64>,
        length: f64,
    ) -> Vector3<f64> {
        bank.outputs()[self.lever]
            .fulcrum_world
            .and_then(|f| {
                wrist_force_through_lever(
                    tip_force_world,
                    wrist_meas_world,
                    &f,
                    length,
                    self.min_lever_arm,
                )
            })
            .unwrap_or_else(Vector3::zeros)
    }
}

/// Renders the virtual wall (step 3 of [`crate::world::World::step`]): the wall force at the
/// selected tip estimate, passed to the wrist through the lever about the selected fulcrum
/// estimate.
#[derive(Debug, Clone)]
pub struct WallRenderer {
    wall: VirtualWall,
    at: RenderAt,
    prev_depth: Option<f64>,
    last_haptic_force_world: Vector3<f64>,
}

impl VirtualWallSection {
    /// The wall plane, below the incision's start position `incision0_world`.
    pub fn wall(&self, incision0_world: &Point3<f64>) -> VirtualWall {
        let normal = Unit::new_normalize(Vector3::from(self.normal));
        VirtualWall {
            point_world: incision0_world - normal.into_inner() * self.depth_below_incision.get(),
            normal_world: normal,
            stiffness: self.stiffness.get(),
            damping: self.damping.get(),
        }
    }

    /// The renderer of this wall, at the tip and about the fulcrum of `bank` the section names
    /// (an unknown label is an error naming `scene_path` and the field).
    pub fn build(
        &self,
        incision0_world: &Point3<f64>,
        bank: &EstimatorBank,
        scene_path: &Path,
    ) -> Result<WallRenderer, SceneError> {
        Ok(WallRenderer {
            wall: self.wall(incision0_world),
            at: RenderAt::resolve(
                &self.tip,
                &self.lever_fulcrum,
                self.min_lever_arm.get(),
                bank,
                scene_path,
                "virtual_wall",
            )?,
            prev_depth: None,
            last_haptic_force_world: Vector3::zeros(),
        })
    }
}

impl WallRenderer {
    /// The wall.
    pub fn wall(&self) -> &VirtualWall {
        &self.wall
    }

    /// The wrist force rendered on the last step (what a hand holding the handle feels), N.
    pub fn last_haptic_force_world(&self) -> Vector3<f64> {
        self.last_haptic_force_world
    }

    /// The wall force at the bank's selected tip estimate, through the lever about its selected
    /// fulcrum estimate, for the measured wrist `wrist_meas_world` of an instrument of `length`
    /// m; `dt` (s) for the penetration rate. `true_penetration` is left NaN: it is known after
    /// the physics step ([`WallRenderer::finish`]).
    pub fn render(
        &mut self,
        bank: &EstimatorBank,
        wrist_meas_world: &Point3<f64>,
        length: f64,
        dt: f64,
    ) -> WallReport {
        let depth = self.at.tip(bank).map(|t| self.wall.penetration(&t));
        let rate = match (depth, self.prev_depth) {
            (Some(d), Some(p)) => (d - p) / dt,
            _ => 0.0,
        };
        self.prev_depth = depth;
        let tip_force = depth.map_or_else(Vector3::zeros, |d| self.wall.tip_force(d, rate));
        let haptic = self
            .at
            .wrist_force(bank, &tip_force, wrist_meas_world, length);
        self.last_haptic_force_world = haptic;
        WallReport {
            true_penetration: f64::NAN,
            estimated_penetration: depth,
            tip_force_world: tip_force,
            haptic_force_world: haptic,
        }
    }

    /// Fills in the true tip's penetration after the step.
    pub fn finish(&self, report: &mut WallReport, true_tip_world: &Point3<f64>) {
        report.true_penetration = self.wall.penetration(true_tip_world);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn wall() -> VirtualWall {
        VirtualWall {
            point_world: Point3::new(0.0, 0.0, -0.075),
            normal_world: Vector3::z_axis(),
            stiffness: 2000.0,
            damping: 0.0,
        }
    }

    #[test]
    fn wall_force_is_stiffness_times_depth_and_only_pushes() {
        let w = wall();
        assert!((w.penetration(&Point3::new(0.3, 0.1, -0.080)) - 0.005).abs() < 1e-15);
        assert!((w.tip_force(0.005, 0.0) - Vector3::new(0.0, 0.0, 10.0)).norm() < 1e-12);
        assert_eq!(w.tip_force(-0.001, -1.0), Vector3::zeros());
        assert_eq!(w.tip_force(f64::NAN, 0.0), Vector3::zeros());
        let damped = VirtualWall { damping: 50.0, ..w };
        // 2000·0.001 + 50·0.01 = 2.5 N; pulling out fast cannot make it attract.
        assert!((damped.tip_force(0.001, 0.01).z - 2.5).abs() < 1e-12);
        assert_eq!(damped.tip_force(0.001, -1.0), Vector3::zeros());
    }

    #[test]
    fn vertical_instrument_passes_the_wall_force_straight_up() {
        // Wrist 32.5 cm above the fulcrum, instrument vertical: the wall normal is axial.
        let f = wrist_force_through_lever(
            &Vector3::new(0.0, 0.0, 4.0),
            &Point3::new(0.0, 0.0, 0.325),
            &Point3::origin(),
            0.4,
            0.01,
        )
        .expect("lever");
        assert!((f - Vector3::new(0.0, 0.0, 4.0)).norm() < 1e-12, "{f}");
    }

    #[test]
    fn horizontal_force_on_a_vertical_instrument_is_reversed_and_scaled_by_the_lever() {
        // Wrist 10 cm above the fulcrum, 30 cm of instrument below: 1 N at the tip towards +y
        // needs 3 N towards −y at the wrist (moments about the fulcrum: 0.3·1 = 0.1·3).
        let f = wrist_force_through_lever(
            &Vector3::new(0.0, 1.0, 0.0),
            &Point3::new(0.0, 0.0, 0.1),
            &Point3::origin(),
            0.4,
            0.01,
        )
        .expect("lever");
        assert!((f - Vector3::new(0.0, -3.0, 0.0)).norm() < 1e-12, "{f}");
    }

    #[test]
    fn too_short_a_lever_is_refused() {
        let p = Point3::new(0.0, 0.0, 0.005);
        let f = Vector3::new(0.0, 1.0, 0.0);
        assert!(wrist_force_through_lever(&f, &p, &Point3::origin(), 0.4, 0.01).is_none());
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        assert!(
            wrist_force_through_lever(
                &nan,
                &Point3::new(0.0, 0.0, 0.2),
                &Point3::origin(),
                0.4,
                0.01
            )
            .is_none()
        );
    }

    #[test]
    fn torques_are_the_jacobian_transpose_and_respect_the_limits() {
        let j = Matrix3::new(0.1, 0.0, 0.2, 0.0, 0.5, 0.0, -0.3, 0.0, 0.4);
        let f = Vector3::new(10.0, -2.0, 5.0);
        // Jᵀ F by hand: [0.1·10 − 0.3·5, 0.5·(−2), 0.2·10 + 0.4·5] = [−0.5, −1, 4].
        let (tau, clamped) = joint_torques(&j, &f, &[0.0; 3], &[20.0, 20.0, 20.0]);
        assert_eq!(tau, [-0.5, -1.0, 4.0]);
        assert!(!clamped);
        let (tau, clamped) = joint_torques(&j, &f, &[0.0, 0.0, -0.5], &[20.0, 0.5, 3.0]);
        assert_eq!(tau, [-0.5, -0.5, 3.0]);
        assert!(clamped);
    }

    proptest! {
        /// The lever preserves the moment about the fulcrum and the axial force, whatever the
        /// pose and the force.
        #[test]
        fn lever_preserves_axial_force_and_moment_about_the_fulcrum(
            px in -0.3..0.3f64, py in -0.3..0.3f64, pz in 0.05..0.35f64,
            fx in -10.0..10.0f64, fy in -10.0..10.0f64, fz in -10.0..10.0f64,
        ) {
            let wrist = Point3::new(px, py, pz);
            let fulcrum = Point3::origin();
            let force = Vector3::new(fx, fy, fz);
            let length = 0.6;
            let fw = wrist_force_through_lever(&force, &wrist, &fulcrum, length, 0.01)
                .expect("lever");
            let u = (fulcrum - wrist).normalize();
            let tip = wrist + u * length;
            prop_assert!((fw.dot(&u) - force.dot(&u)).abs() < 1e-9);
            let m_tip = (tip - fulcrum).cross(&force);
            let m_wrist = (wrist - fulcrum).cross(&fw);
            prop_assert!((m_tip - m_wrist).norm() < 1e-9, "{} vs {}", m_tip, m_wrist);
        }
    }
}
