//! The standard linear solid (Zener) lateral wall.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState};
use super::{FitParameter, FitSpec, LateralModel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Standard linear solid (Zener): a spring `k∞` in parallel with a Maxwell arm (spring `k₁` in
/// series with a damper, relaxation time τ). Its force relaxes from `(k∞ + k₁) δ` to `k∞ δ`
/// after a step. The Maxwell arm's force is integrated exactly for a velocity constant over `dt`.
///
/// Scene: `lateral = { kind = "standard-linear-solid", stiffness_equilibrium = 1000.0,
/// stiffness_maxwell = 2000.0, relaxation_time = 0.2 }`; it starts relaxed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StandardLinearSolid {
    /// Equilibrium stiffness k∞, N/m.
    pub stiffness_equilibrium: f64,
    /// Maxwell arm stiffness k₁, N/m.
    pub stiffness_maxwell: f64,
    /// Relaxation time τ = c₁/k₁, s.
    pub relaxation_time: f64,
    #[serde(skip)]
    maxwell_force: Vector3<f64>,
}

impl StandardLinearSolid {
    /// A relaxed solid.
    pub fn new(stiffness_equilibrium: f64, stiffness_maxwell: f64, relaxation_time: f64) -> Self {
        Self {
            stiffness_equilibrium,
            stiffness_maxwell,
            relaxation_time,
            maxwell_force: Vector3::zeros(),
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness_equilibrium", self.stiffness_equilibrium)?;
        Invalid::non_negative("stiffness_maxwell", self.stiffness_maxwell)?;
        Invalid::positive("relaxation_time", self.relaxation_time)
    }
}

impl StandardLinearSolid {
    /// How `fulcrum fit-wall` fits it: every parameter positive (logs); from half the secant
    /// stiffness in each spring and a tenth of the record as the relaxation time.
    pub const FIT: FitSpec<LateralModel> = FitSpec {
        parameters: &[
            FitParameter::log("stiffness_equilibrium", "N/m"),
            FitParameter::log("stiffness_maxwell", "N/m"),
            FitParameter::log("relaxation_time", "s"),
        ],
        start: |r| {
            vec![
                (0.5 * r.secant_stiffness).ln(),
                (0.5 * r.secant_stiffness).ln(),
                (r.span / 10.0).ln(),
            ]
        },
        model: |p| LateralModel::StandardLinearSolid(StandardLinearSolid::new(p[0], p[1], p[2])),
    };
}

impl BodyWall for StandardLinearSolid {
    /// The equilibrium spring is implicit, and so is the Maxwell arm's response to this step's
    /// velocity: over a step `F₁ ← e^{−dt/τ} F₁ + k₁ τ (1 − e^{−dt/τ}) v` is a damper of
    /// `c = k₁ τ (1 − e^{−dt/τ})` on top of the decaying memory `e^{−dt/τ} F₁` (explicit).
    fn implicit_lateral(&self, dt: f64) -> ImplicitLateral {
        ImplicitLateral {
            stiffness: self.stiffness_equilibrium,
            damping: self.maxwell_gain(dt),
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, dt: f64) -> BodyWallWrench {
        // The Maxwell force at the end of the step, predicted with the velocity at its start.
        let decay = (-dt / self.relaxation_time).exp();
        let f1 = self.maxwell_force * decay + s.lateral_velocity() * self.maxwell_gain(dt);
        BodyWallWrench {
            force_world: -s.lateral_offset() * self.stiffness_equilibrium - f1,
            torque_world: Vector3::zeros(),
        }
    }
    fn advance(&mut self, s: &ShaftState, dt: f64) {
        // dF₁/dt = k₁ v − F₁/τ  ⇒  F₁(t+dt) = e^{−dt/τ} F₁ + k₁ τ (1 − e^{−dt/τ}) v, with the
        // velocity the step produced.
        let decay = (-dt / self.relaxation_time).exp();
        self.maxwell_force =
            self.maxwell_force * decay + s.lateral_velocity() * self.maxwell_gain(dt);
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let arm = if self.stiffness_maxwell > 0.0 {
            0.5 * self.maxwell_force.norm_squared() / self.stiffness_maxwell
        } else {
            0.0
        };
        0.5 * self.stiffness_equilibrium * s.lateral_offset().norm_squared() + arm
    }
    fn reset(&mut self) {
        self.maxwell_force = Vector3::zeros();
    }
}

impl StandardLinearSolid {
    /// `k₁ τ (1 − e^{−dt/τ})`: the Maxwell arm's force per unit velocity over a step.
    fn maxwell_gain(&self, dt: f64) -> f64 {
        -self.stiffness_maxwell * self.relaxation_time * (-dt / self.relaxation_time).exp_m1()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body_wall::test_support::shaft;
    use proptest::prelude::*;

    const K_INF: f64 = 500.0;
    const K1: f64 = 1500.0;
    const TAU: f64 = 0.2;

    /// The force now, after the last `advance` (no step ahead).
    fn now(m: &StandardLinearSolid, s: &ShaftState) -> Vector3<f64> {
        m.wrench(s, 0.0).force_world
    }

    /// Step response: a step to x, then held, is `F(t) = k∞ x + k₁ x e^{−t/τ}` — `(k∞ + k₁) x`
    /// at once, `k∞ x` relaxed, time constant τ. The model cannot jump: the step is a ramp over
    /// one step of h = 10 µs, after which its Maxwell force is `k₁ x (τ/h)(1 − e^{−h/τ})`, short
    /// of `k₁ x` by h/(2τ) = 2.5e-5 relative; the hold is integrated with the model's own update
    /// at 1 ms and its decay over a held step is exact, so the whole response is within h/τ of
    /// the analytic exponential, and the time constant read off it is τ to rounding.
    #[test]
    fn step_response_is_instantaneous_then_relaxes_with_tau() {
        let mut m = StandardLinearSolid::new(K_INF, K1, TAU);
        let x = 0.001;
        let h = 1e-5;
        let held = shaft(Vector3::new(x, 0.0, 0.0), Vector3::zeros());
        m.advance(
            &shaft(Vector3::new(x, 0.0, 0.0), Vector3::new(x / h, 0.0, 0.0)),
            h,
        );
        let tol = h / TAU * K1 * x;
        let f0 = -now(&m, &held).x;
        assert!((f0 - (K_INF + K1) * x).abs() < tol, "{f0}");
        let dt = 1e-3;
        let mut maxwell = Vec::new();
        for step in 1..=1000 {
            m.advance(&held, dt);
            let t = step as f64 * dt;
            let f = -now(&m, &held).x;
            let analytic = K_INF * x + K1 * x * (-t / TAU).exp();
            assert!((f - analytic).abs() < tol, "t = {t}: {f} vs {analytic}");
            maxwell.push((t, f - K_INF * x));
        }
        // Relaxed after 5τ: k∞ x, up to k₁ x e^{−5} of the Maxwell arm.
        let (_, last) = maxwell[maxwell.len() - 1];
        assert!(last > 0.0 && last < K1 * x * (-5f64).exp() * (1.0 + 1e-9));
        // τ from the decay between t = 0.1 s and 0.9 s.
        let (t1, m1) = maxwell[99];
        let (t2, m2) = maxwell[899];
        let tau = (t2 - t1) / (m1 / m2).ln();
        assert!((tau - TAU).abs() < 1e-9 * TAU, "{tau}");
    }

    /// A ramp δ = R t from rest: `F = k∞ R t + k₁ τ R (1 − e^{−t/τ})`. The update is exact for a
    /// velocity constant over the step, so at any dt the error is rounding only.
    #[test]
    fn ramp_response_is_exact_at_any_step() {
        let rate = 0.02;
        for dt in [1e-4f64, 1e-2] {
            let mut m = StandardLinearSolid::new(K_INF, K1, TAU);
            let steps = (0.5 / dt).round() as usize;
            for step in 1..=steps {
                let t = step as f64 * dt;
                let s = shaft(
                    Vector3::new(0.0, rate * t, 0.0),
                    Vector3::new(0.0, rate, 0.0),
                );
                m.advance(&s, dt);
                let f = -now(&m, &s).y;
                let analytic = K_INF * rate * t + K1 * TAU * rate * (1.0 - (-t / TAU).exp());
                assert!(
                    (f - analytic).abs() < 1e-9 * analytic,
                    "dt {dt}, t {t}: {f}"
                );
            }
        }
    }

    /// Relaxed and at rest: no force, no energy.
    #[test]
    fn relaxed_at_rest_gives_no_force() {
        let m = StandardLinearSolid::new(K_INF, K1, TAU);
        let still = shaft(Vector3::zeros(), Vector3::zeros());
        assert_eq!(m.wrench(&still, 1e-3).force_world, Vector3::zeros());
        assert!(m.stored_energy(&still).abs() < 1e-18);
    }

    /// The declared implicit part is the wrench's tangent over the step: ∂F/∂δ = −k∞ and
    /// ∂F/∂v = −k₁ τ (1 − e^{−dt/τ}) (central differences on a map linear in δ and v: rounding
    /// only), with the Maxwell arm loaded so its memory is not zero.
    #[test]
    fn implicit_lateral_is_the_tangent_over_the_step() {
        let mut m = StandardLinearSolid::new(K_INF, K1, TAU);
        m.advance(
            &shaft(Vector3::new(0.001, 0.0, 0.0), Vector3::new(0.5, 0.2, 0.0)),
            2e-3,
        );
        let dt = 1e-3;
        let i = m.implicit_lateral(dt);
        let gain = K1 * TAU * (1.0 - (-dt / TAU).exp());
        assert!((i.stiffness - K_INF).abs() < 1e-12);
        assert!((i.damping - gain).abs() < 1e-12 * gain, "{}", i.damping);
        assert_eq!(i.stiff_axis, None);
        let (d, v) = (
            Vector3::new(0.001, -0.002, 0.0),
            Vector3::new(0.03, 0.01, 0.0),
        );
        let f = |d: Vector3<f64>, v: Vector3<f64>| m.wrench(&shaft(d, v), dt).force_world;
        let h = 1e-6;
        for a in [Vector3::x(), Vector3::y()] {
            let kd = -(f(d + a * h, v) - f(d - a * h, v)) / (2.0 * h);
            let cv = -(f(d, v + a * h) - f(d, v - a * h)) / (2.0 * h);
            assert!((kd - a * i.stiffness).norm() < 1e-6, "{kd:?}");
            assert!((cv - a * i.damping).norm() < 1e-6, "{cv:?}");
        }
    }

    /// `reset` relaxes the Maxwell arm: the loaded model becomes a fresh one.
    #[test]
    fn reset_relaxes_the_maxwell_arm() {
        let fresh = StandardLinearSolid::new(K_INF, K1, TAU);
        let mut m = fresh;
        let s = shaft(Vector3::new(0.002, 0.0, 0.0), Vector3::new(0.4, 0.0, 0.0));
        m.advance(&s, 5e-3);
        let still = shaft(Vector3::zeros(), Vector3::zeros());
        assert!(
            m.wrench(&still, 0.0).force_world.norm() > 0.1,
            "memory before reset"
        );
        m.reset();
        assert_eq!(m, fresh);
        assert_eq!(m.wrench(&still, 0.0).force_world, Vector3::zeros());
    }

    proptest! {
        /// Energy balance over random piecewise-constant velocities (the model's own
        /// assumption over a step, under which its update is exact). Over a step of h at
        /// constant v, with `a = F₁(0)`, `b = k₁ τ v`, `E = e^{−t/τ}`, `Q = 1 − E`,
        /// `F₁(t) = a E + b Q`: the work put in, `W = ∫ (k∞ δ + F₁)·v dt`, is the change of the
        /// stored energy `½ k∞ δ² + |F₁|²/(2 k₁)` plus the damper's dissipation
        /// `∫ |F₁|²/(k₁ τ) dt ≥ 0`, all integrated in closed form here with r = h/τ,
        /// `q = 1 − e^{−r}`: `∫E = τ q`, `∫Q = τ (r − q)`, `∫E² = τ (1 − e^{−2r})/2`,
        /// `∫EQ = τ q²/2`, `∫Q² = τ (r − q − q²/2)` (q by `exp_m1`: written as `1 − e^{−r}`
        /// its rounding, ~1e-16/r², would swamp the tolerance at r ~ 1e-4). Relative
        /// tolerance 1e-9 of the energies in play: the remaining cancellations cost ~1e-12.
        #[test]
        fn energy_put_in_is_stored_plus_dissipated(
            k_inf in 0.0f64..5e3, k1 in 1.0f64..5e3, tau in 0.01f64..1.0,
            steps in proptest::collection::vec(
                (1e-4f64..0.05, -0.2f64..0.2, -0.2f64..0.2), 1..30),
        ) {
            let mut m = StandardLinearSolid::new(k_inf, k1, tau);
            let mut d = Vector3::zeros();
            for (h, vx, vy) in steps {
                let v = Vector3::new(vx, vy, 0.0);
                let a = m.maxwell_force;
                let b = v * (k1 * tau);
                let e0 = m.stored_energy(&shaft(d, v));
                let d1 = d + v * h;
                let s1 = shaft(d1, v);
                m.advance(&s1, h);
                let e1 = m.stored_energy(&s1);
                let r = h / tau;
                let q = -(-r).exp_m1();
                let q2 = -(-2.0 * r).exp_m1();
                let work = k_inf * (d.dot(&v) * h + 0.5 * v.norm_squared() * h * h)
                    + v.dot(&(a * (tau * q) + b * (tau * (r - q))));
                let dissipated = (a.norm_squared() * 0.5 * q2
                    + a.dot(&b) * q * q
                    + b.norm_squared() * (r - q - 0.5 * q * q))
                    / k1;
                prop_assert!(dissipated >= 0.0);
                let scale = work.abs() + e0 + e1 + dissipated;
                prop_assert!(
                    (work - (e1 - e0) - dissipated).abs() <= 1e-9 * scale + 1e-18,
                    "W {work}, ΔE {}, D {dissipated}", e1 - e0
                );
                d = d1;
            }
        }
    }
}
