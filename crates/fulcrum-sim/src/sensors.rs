//! Orientation sensor models of the kinematic experiments (Sec. V-A to V-C): the true instrument
//! direction, perturbed by isotropic Gaussian noise, quantized, or dropped.

use crate::range::{NonNegative, Probability};
use fulcrum_estimation::frame_centred_on;
use nalgebra::{Unit, Vector3};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Perturbs a direction by an isotropic Gaussian angular error: a tangent vector `v` with
/// independent N(0, σ²) components along two orthonormal tangent axes, applied along the great
/// circle (`i' = cos‖v‖ i + sin‖v‖ v/‖v‖`). The error's distribution does not depend on the
/// direction, which is what eq. 8 models with σβ = σα / cos α.
pub fn perturb_isotropic<R: Rng + ?Sized>(
    dir_world: &Unit<Vector3<f64>>,
    sigma: f64,
    rng: &mut R,
) -> Unit<Vector3<f64>> {
    if sigma == 0.0 {
        return *dir_world;
    }
    let frame = frame_centred_on(dir_world);
    let e1 = frame.matrix().row(1).transpose();
    let e2 = frame.matrix().row(2).transpose();
    let n1: f64 = StandardNormal.sample(rng);
    let n2: f64 = StandardNormal.sample(rng);
    let v = e1 * (n1 * sigma) + e2 * (n2 * sigma);
    let angle = v.norm();
    if angle == 0.0 {
        return *dir_world;
    }
    Unit::new_normalize(dir_world.into_inner() * angle.cos() + v * (angle.sin() / angle))
}

/// Angles `(a, b)` of a two-axis gimbal (rotation `b` about world x, then `a` about world y,
/// applied to the straight-down direction): `i = (−cos b sin a, sin b, −cos b cos a)`. Regular for
/// a vertical instrument; singular only for a horizontal one along y.
pub fn gimbal_angles(dir_world: &Unit<Vector3<f64>>) -> (f64, f64) {
    let i = dir_world.into_inner();
    ((-i.x).atan2(-i.z), i.y.clamp(-1.0, 1.0).asin())
}

/// Inverse of [`gimbal_angles`].
pub fn direction_from_gimbal(a: f64, b: f64) -> Unit<Vector3<f64>> {
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    Unit::new_normalize(Vector3::new(-cb * sa, sb, -cb * ca))
}

/// Rounds `x` to the nearest multiple of `step` (no-op for `step == 0`).
pub fn quantize(x: f64, step: f64) -> f64 {
    if step > 0.0 {
        (x / step).round() * step
    } else {
        x
    }
}

/// The kinematic orientation sensor: isotropic noise, then quantization of the gimbal angles,
/// then random dropouts. All angles in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DirectionSensor {
    /// Standard deviation of the isotropic angular noise, rad.
    pub noise_std: f64,
    /// Quantization step of each gimbal angle, rad (0: none).
    pub quantization_step: f64,
    /// Probability that a sample is missing.
    pub dropout_probability: f64,
}

impl DirectionSensor {
    /// One reading of the true direction, or `None` for a dropout.
    pub fn read<R: Rng + ?Sized>(
        &self,
        dir_world: &Unit<Vector3<f64>>,
        rng: &mut R,
    ) -> Option<Unit<Vector3<f64>>> {
        let noisy = perturb_isotropic(dir_world, self.noise_std, rng);
        let out = if self.quantization_step > 0.0 {
            let (a, b) = gimbal_angles(&noisy);
            direction_from_gimbal(
                quantize(a, self.quantization_step),
                quantize(b, self.quantization_step),
            )
        } else {
            noisy
        };
        if self.dropout_probability > 0.0 && rng.random::<f64>() < self.dropout_probability {
            return None;
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn isotropic_noise_has_the_requested_spread_in_every_direction() {
        let sigma = 1f64.to_radians();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for d in [Vector3::new(0.0, 0.0, -1.0), Vector3::new(1.0, 1.0, 0.2)] {
            let u = Unit::new_normalize(d);
            let n = 20_000;
            let mean_sq: f64 = (0..n)
                .map(|_| perturb_isotropic(&u, sigma, &mut rng).angle(&u).powi(2))
                .sum::<f64>()
                / n as f64;
            // The angle² of a 2-D isotropic Gaussian has mean 2σ²; 20k samples give a relative
            // standard error of 1/√20000 ≈ 0.7 %, so 3 % is a > 4σ bound.
            let ratio = mean_sq / (2.0 * sigma * sigma);
            assert!((ratio - 1.0).abs() < 0.03, "{d:?}: {ratio}");
        }
    }

    #[test]
    fn quantization_snaps_gimbal_angles() {
        let step = 0.5f64.to_radians();
        let s = DirectionSensor {
            quantization_step: step,
            ..DirectionSensor::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let u = direction_from_gimbal(0.1234, -0.0567);
        let q = s.read(&u, &mut rng).expect("no dropout");
        let (a, b) = gimbal_angles(&q);
        assert!((a / step - (a / step).round()).abs() < 1e-9);
        assert!((b / step - (b / step).round()).abs() < 1e-9);
        assert!(q.angle(&u) <= step);
    }

    proptest! {
        #[test]
        fn gimbal_round_trip(a in -1.4f64..1.4, b in -1.4f64..1.4) {
            let (a2, b2) = gimbal_angles(&direction_from_gimbal(a, b));
            prop_assert!((a - a2).abs() < 1e-9 && (b - b2).abs() < 1e-9);
        }
    }
}

/// The robot's joint sensors: encoders on the actuated joints, potentiometers on the wrist.
/// All angles in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointSensors {
    /// Encoder resolution of the actuated joints, rad.
    pub encoder_resolution: f64,
    /// Gaussian noise of the actuated joints, rad.
    pub encoder_noise_std: f64,
    /// Gaussian noise of each wrist potentiometer, rad.
    pub wrist_noise_std: f64,
    /// Quantization step of the potentiometers, rad.
    pub wrist_quantization: f64,
    /// Probability that a whole sample is lost.
    pub dropout_probability: f64,
}

/// `[sensors]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsSection {
    /// Encoder resolution of the actuated joints, degrees (default: 0.001, µm at the wrist).
    pub encoder_resolution_deg: NonNegative,
    /// Gaussian noise on the actuated joints, degrees (default: 0).
    pub encoder_noise_std_deg: NonNegative,
    /// Gaussian noise on each wrist potentiometer, degrees (default: 0.2, as the paper measured).
    pub wrist_noise_std_deg: NonNegative,
    /// Quantization step of the potentiometers, degrees (default: 0).
    pub wrist_quantization_deg: NonNegative,
    /// Probability that a whole sample is lost (default: 0).
    pub dropout_probability: Probability,
}

impl Default for SensorsSection {
    fn default() -> Self {
        Self {
            encoder_resolution_deg: NonNegative::of(0.001),
            encoder_noise_std_deg: NonNegative::of(0.0),
            wrist_noise_std_deg: NonNegative::of(0.2),
            wrist_quantization_deg: NonNegative::of(0.0),
            dropout_probability: Probability::of(0.0),
        }
    }
}

impl SensorsSection {
    /// The sensor model (degrees of the scene converted to radians).
    pub fn build(&self) -> JointSensors {
        JointSensors {
            encoder_resolution: self.encoder_resolution_deg.get().to_radians(),
            encoder_noise_std: self.encoder_noise_std_deg.get().to_radians(),
            wrist_noise_std: self.wrist_noise_std_deg.get().to_radians(),
            wrist_quantization: self.wrist_quantization_deg.get().to_radians(),
            dropout_probability: self.dropout_probability.get(),
        }
    }
}

impl JointSensors {
    /// Reads the true angles `q_true` into `q_measured`; `false` when the sample is lost.
    pub fn read<R: Rng + ?Sized>(
        &self,
        q_true: &[f64],
        actuated: &[usize],
        wrist: &[usize],
        rng: &mut R,
        q_measured: &mut [f64],
    ) -> bool {
        q_measured.copy_from_slice(q_true);
        for &k in actuated {
            let noise: f64 = StandardNormal.sample(rng);
            q_measured[k] = quantize(
                q_true[k] + noise * self.encoder_noise_std,
                self.encoder_resolution,
            );
        }
        for &k in wrist {
            let noise: f64 = StandardNormal.sample(rng);
            q_measured[k] = quantize(
                q_true[k] + noise * self.wrist_noise_std,
                self.wrist_quantization,
            );
        }
        !(self.dropout_probability > 0.0 && rng.random::<f64>() < self.dropout_probability)
    }
}
