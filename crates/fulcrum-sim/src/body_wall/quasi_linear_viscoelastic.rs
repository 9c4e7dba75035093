//! Fung's quasi-linear viscoelastic (QLV) lateral wall.

use super::{BodyWall, BodyWallWrench, ImplicitLateral, Invalid, ShaftState};
use super::{FitParameter, FitSpec, LateralModel};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The instantaneous elastic response of a QLV wall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ElasticResponse {
    /// `Fₑ(δ) = k δ`.
    #[default]
    Linear,
    /// `Fₑ(δ) = k δ₀ (e^{δ/δ₀} − 1)` (δ₀ = `length`).
    Exponential,
}

/// The most Prony terms.
pub const MAX_PRONY_TERMS: usize = 8;

/// Fung's quasi-linear viscoelasticity: the force is the elastic response convolved with a
/// reduced relaxation function,
///
/// `F(t) = ∫₀ᵗ G(t − s) dFₑ(δ(s))/ds ds`,  `G(t) = g∞ + Σᵢ gᵢ e^{−t/τᵢ}`,  `G(0) = g∞ + Σᵢ gᵢ = 1`,
///
/// along the deflection (as a vector: `Fₑ` points along δ⃗). A step held at δ relaxes from
/// `Fₑ(δ)` to `g∞ Fₑ(δ)`. With the Prony series the convolution is recursive: per term,
/// `hᵢ ← e^{−Δ/τᵢ} hᵢ + gᵢ (τᵢ/Δ)(1 − e^{−Δ/τᵢ}) ΔFₑ` (exact for `Fₑ` linear in time over the step),
/// `F = g∞ Fₑ + Σ hᵢ`: O(terms) per step, no history buffer.
///
/// With a linear response this is the generalised Maxwell model (a spring `g∞ k` beside arms of
/// springs `gᵢ k` and dampers `gᵢ k τᵢ`), and its stored energy `½ g∞ k δ² + Σ |hᵢ|²/(2 gᵢ k)`
/// is exact; with the exponential response the same formula uses the small-deflection stiffness
/// (an estimate). To the implicit trocar joint it declares the step's tangent
/// `kₜ (g∞ + Σ gᵢ (τᵢ/Δ)(1 − e^{−Δ/τᵢ}))`, `kₜ` the elastic tangent at the last deflection.
///
/// Scene: `lateral = { kind = "quasi-linear-viscoelastic", elastic = "exponential", stiffness =
/// 1500.0, length = 0.01, g_infinity = 0.4, prony = [[0.4, 0.05], [0.2, 2.0]] }` (each term
/// `[gᵢ, τᵢ in s]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuasiLinearViscoelastic {
    /// The instantaneous response (default: linear).
    #[serde(default)]
    pub elastic: ElasticResponse,
    /// k: the response's stiffness at zero deflection, N/m.
    pub stiffness: f64,
    /// δ₀ of the exponential response, m (needed for `elastic = "exponential"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    /// g∞: the fraction of the force left after full relaxation.
    pub g_infinity: f64,
    /// The Prony terms `[gᵢ, τᵢ]` (τᵢ in s), at most 8.
    pub prony: Vec<[f64; 2]>,
    #[serde(skip)]
    state: QlvState,
}

#[derive(Debug, Clone, PartialEq, Default)]
struct QlvState {
    /// `Fₑ` at the last step's end (a vector along δ⃗), N.
    elastic_world: Vector3<f64>,
    /// The terms' memory, N.
    memory_world: Vec<Vector3<f64>>,
    /// The last deflection, m.
    deflection: f64,
}

impl QuasiLinearViscoelastic {
    /// A relaxed wall.
    pub fn new(
        elastic: ElasticResponse,
        stiffness: f64,
        length: Option<f64>,
        g_infinity: f64,
        prony: Vec<[f64; 2]>,
    ) -> Self {
        Self {
            elastic,
            stiffness,
            length,
            g_infinity,
            prony,
            state: QlvState::default(),
        }
    }

    /// Checks the parameters: k ≥ 0, δ₀ > 0 for the exponential response, gs ≥ 0 summing to 1
    /// (to 1e-6: Fung's normalisation, so k is the instantaneous stiffness), τs > 0.
    pub fn validate(&self) -> Result<(), Invalid> {
        Invalid::non_negative("stiffness", self.stiffness)?;
        match (self.elastic, self.length) {
            (ElasticResponse::Exponential, None) => {
                return Err(Invalid {
                    field: "length",
                    value: f64::NAN,
                    requirement: "given for elastic = \"exponential\" (δ₀, m)",
                });
            }
            (ElasticResponse::Exponential, Some(l)) => Invalid::positive("length", l)?,
            (ElasticResponse::Linear, Some(l)) => {
                return Err(Invalid {
                    field: "length",
                    value: l,
                    requirement: "left out for elastic = \"linear\"",
                });
            }
            (ElasticResponse::Linear, None) => {}
        }
        Invalid::non_negative("g_infinity", self.g_infinity)?;
        if self.prony.len() > MAX_PRONY_TERMS {
            return Err(Invalid {
                field: "prony",
                value: self.prony.len() as f64,
                requirement: "at most 8 terms",
            });
        }
        for [g, tau] in &self.prony {
            Invalid::non_negative("prony", *g)?;
            Invalid::positive("prony", *tau)?;
        }
        let sum = self.g_infinity + self.prony.iter().map(|[g, _]| g).sum::<f64>();
        if (sum - 1.0).abs() > 1e-6 {
            return Err(Invalid {
                field: "g_infinity",
                value: sum,
                requirement: "such that g_infinity + Σ gᵢ = 1 (Fung's normalised G(0)); this is the sum",
            });
        }
        Ok(())
    }

    /// `Fₑ(δ)` for δ ≥ 0, N.
    pub fn elastic_magnitude(&self, x: f64) -> f64 {
        match (self.elastic, self.length) {
            (ElasticResponse::Exponential, Some(l)) => self.stiffness * l * (x / l).exp_m1(),
            _ => self.stiffness * x,
        }
    }

    /// `dFₑ/dδ` at δ ≥ 0, N/m.
    fn elastic_tangent(&self, x: f64) -> f64 {
        match (self.elastic, self.length) {
            (ElasticResponse::Exponential, Some(l)) => self.stiffness * (x / l).exp(),
            _ => self.stiffness,
        }
    }

    /// `Fₑ` as a vector along the deflection.
    fn elastic_world(&self, s: &ShaftState) -> (Vector3<f64>, f64) {
        let d = s.lateral_offset();
        let x = d.norm();
        if x > 0.0 {
            (d / x * self.elastic_magnitude(x), x)
        } else {
            (Vector3::zeros(), 0.0)
        }
    }

    /// Per term: its decay over `dt` and its gain on this step's change of `Fₑ`.
    fn factors(&self, dt: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        term_factors(&self.prony, dt)
    }

    fn memory(&self, k: usize) -> Vector3<f64> {
        self.state
            .memory_world
            .get(k)
            .copied()
            .unwrap_or_else(Vector3::zeros)
    }
}

/// Per Prony term `[g, τ]`: its decay over `dt` and its gain on a step's change of `Fₑ`.
fn term_factors(prony: &[[f64; 2]], dt: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
    prony.iter().map(move |[g, tau]| {
        let r = dt / tau;
        // (1 − e^{−r})/r, → 1 for r → 0.
        let gain = if r > 1e-12 { -(-r).exp_m1() / r } else { 1.0 };
        ((-r).exp(), g * gain)
    })
}

impl QuasiLinearViscoelastic {
    /// How `fulcrum fit-wall` fits it: the exponential response with one Prony term; `k`, `δ₀`
    /// and `τ` positive (logs), `g∞` in (0, 1); from the secant stiffness, `δ₀` the largest
    /// deflection, `g∞ = 0.5` and a tenth of the record as `τ`.
    pub const FIT: FitSpec<LateralModel> = FitSpec {
        parameters: &[
            FitParameter::log("stiffness", "N/m"),
            FitParameter::log("length", "m"),
            FitParameter::logistic("g_infinity", "", 0.0, 1.0),
            FitParameter::log("relaxation_time", "s"),
        ],
        start: |r| {
            vec![
                r.secant_stiffness.ln(),
                r.max_deflection.ln(),
                0.0,
                (r.span / 10.0).ln(),
            ]
        },
        model: |p| {
            LateralModel::QuasiLinearViscoelastic(QuasiLinearViscoelastic::new(
                ElasticResponse::Exponential,
                p[0],
                Some(p[1]),
                p[2],
                vec![[1.0 - p[2], p[3]]],
            ))
        },
    };
}

impl BodyWall for QuasiLinearViscoelastic {
    fn implicit_lateral(&self, dt: f64) -> ImplicitLateral {
        let step_gain: f64 = self.factors(dt).map(|(_, gain)| gain).sum();
        ImplicitLateral {
            stiffness: self.elastic_tangent(self.state.deflection) * (self.g_infinity + step_gain),
            damping: 0.0,
            stiff_axis: None,
        }
    }
    fn wrench(&self, s: &ShaftState, dt: f64) -> BodyWallWrench {
        let (fe, _) = self.elastic_world(s);
        let change = fe - self.state.elastic_world;
        let mut f = fe * self.g_infinity;
        for (k, (decay, gain)) in self.factors(dt).enumerate() {
            f += self.memory(k) * decay + change * gain;
        }
        BodyWallWrench {
            force_world: -f,
            torque_world: Vector3::zeros(),
        }
    }
    fn advance(&mut self, s: &ShaftState, dt: f64) {
        let (fe, x) = self.elastic_world(s);
        let change = fe - self.state.elastic_world;
        // In place: no allocation in the 1 kHz loop (the first step sizes the memory).
        let memory = &mut self.state.memory_world;
        memory.resize(self.prony.len(), Vector3::zeros());
        for (m, (decay, gain)) in memory.iter_mut().zip(term_factors(&self.prony, dt)) {
            *m = *m * decay + change * gain;
        }
        self.state.elastic_world = fe;
        self.state.deflection = x;
    }
    fn stored_energy(&self, s: &ShaftState) -> f64 {
        let x = s.lateral_offset().norm();
        let elastic = match (self.elastic, self.length) {
            (ElasticResponse::Exponential, Some(l)) => {
                self.stiffness * l * (l * (x / l).exp_m1() - x)
            }
            _ => 0.5 * self.stiffness * x * x,
        };
        let arms: f64 = self
            .prony
            .iter()
            .enumerate()
            .filter(|(_, [g, _])| *g > 0.0 && self.stiffness > 0.0)
            .map(|(k, [g, _])| self.memory(k).norm_squared() / (2.0 * g * self.stiffness))
            .sum();
        self.g_infinity * elastic + arms
    }
    fn reset(&mut self) {
        self.state = QlvState::default();
    }
}

#[cfg(test)]
mod tests {
    use super::super::StandardLinearSolid;
    use super::*;
    use crate::body_wall::test_support::shaft;
    use proptest::prelude::*;

    fn at(d: Vector3<f64>) -> ShaftState {
        shaft(d, Vector3::zeros())
    }

    /// The force now, after the last `advance` (no step ahead).
    fn now(m: &QuasiLinearViscoelastic, s: &ShaftState) -> Vector3<f64> {
        m.wrench(s, 0.0).force_world
    }

    /// Applies a step to `d` from rest (a ramp over one step of `h`, the model's own assumption
    /// of `Fₑ` linear in time over a step), then holds it for `n` steps of `dt`, checking the
    /// force after each held step against `Fₑ(|d|) G(t)`, `G(t) = g∞ + Σ gᵢ e^{−t/τᵢ}`, t from
    /// the ramp's end. After the ramp each term holds `gᵢ Fₑ (τᵢ/h)(1 − e^{−h/τᵢ})`, short of
    /// `gᵢ Fₑ` by h/(2τᵢ); the held decay is exact, so the tolerance is `Fₑ Σ gᵢ h/τᵢ`.
    /// Returns the force magnitude after each held step.
    fn step_and_hold(
        m: &mut QuasiLinearViscoelastic,
        d: Vector3<f64>,
        fe: f64,
        h: f64,
        dt: f64,
        n: usize,
    ) -> Vec<f64> {
        let relax = |t: f64| {
            m.g_infinity
                + m.prony
                    .iter()
                    .map(|[g, tau]| g * (-t / tau).exp())
                    .sum::<f64>()
        };
        let tol = fe * m.prony.iter().map(|[g, tau]| g * h / tau).sum::<f64>();
        let expected: Vec<f64> = (0..=n).map(|k| fe * relax(k as f64 * dt)).collect();
        m.advance(&shaft(d, d / h), h);
        let mut out = Vec::new();
        for (k, want) in expected.into_iter().enumerate() {
            if k > 0 {
                m.advance(&at(d), dt);
            }
            let f = now(m, &at(d));
            // Along −δ̂.
            assert!((f + d.normalize() * f.norm()).norm() < 1e-12 * fe, "{f:?}");
            assert!(
                (f.norm() - want).abs() < tol,
                "t = {}: {} vs {want}",
                k as f64 * dt,
                f.norm()
            );
            out.push(f.norm());
        }
        out
    }

    /// Step response, linear response: `F(t) = k x G(t)` — `k x` at once (G(0) = 1), relaxing
    /// to `g∞ k x` (here within e^{−10} of the slow term after 5 s).
    #[test]
    fn linear_step_response_is_k_x_times_the_relaxation_function() {
        let (k, g_inf) = (3000.0, 0.4);
        let mut m = QuasiLinearViscoelastic::new(
            ElasticResponse::Linear,
            k,
            None,
            g_inf,
            vec![[0.4, 0.05], [0.2, 0.5]],
        );
        assert_eq!(m.validate(), Ok(()));
        let x = 0.002;
        let f = step_and_hold(&mut m, Vector3::new(x, 0.0, 0.0), k * x, 1e-6, 1e-3, 5000);
        assert!((f[0] - k * x).abs() < 1e-4 * k * x, "{}", f[0]);
        let relaxed = f[f.len() - 1];
        assert!(relaxed > g_inf * k * x && relaxed < g_inf * k * x + 0.2 * k * x * 5e-5);
    }

    /// One Prony term: the time constant read off the held decay `F − g∞ k x ∝ e^{−t/τ}` is τ
    /// (the held update is exact, so to rounding).
    #[test]
    fn one_term_relaxes_with_its_time_constant() {
        let (k, g_inf, tau) = (1000.0, 0.3, 0.12);
        let mut m =
            QuasiLinearViscoelastic::new(ElasticResponse::Linear, k, None, g_inf, vec![[0.7, tau]]);
        let x = 0.003;
        let f = step_and_hold(&mut m, Vector3::new(0.0, -x, 0.0), k * x, 1e-6, 1e-3, 600);
        let (m1, m2) = (f[100] - g_inf * k * x, f[500] - g_inf * k * x);
        let read = 0.4 / (m1 / m2).ln();
        assert!((read - tau).abs() < 1e-8 * tau, "{read}");
    }

    /// Exponential response: QLV is separable, `F(t) = Fₑ(x) G(t)` with
    /// `Fₑ = k δ₀ (e^{x/δ₀} − 1)`; at x = δ₀ ln 3 that is `2 k δ₀`, in an oblique direction.
    #[test]
    fn exponential_step_response_is_separable() {
        let (k, l) = (1500.0, 0.01);
        let mut m = QuasiLinearViscoelastic::new(
            ElasticResponse::Exponential,
            k,
            Some(l),
            0.4,
            vec![[0.4, 0.05], [0.2, 2.0]],
        );
        assert_eq!(m.validate(), Ok(()));
        assert!((m.elastic_magnitude(l * 3f64.ln()) - 2.0 * k * l).abs() < 1e-12);
        let d = Vector3::new(0.6, 0.8, 0.0) * (l * 3f64.ln());
        let f = step_and_hold(&mut m, d, 2.0 * k * l, 1e-6, 1e-3, 400);
        assert!((f[0] - 2.0 * k * l).abs() < 1e-4 * k * l);
    }

    /// Relaxed and at rest: no force, no energy.
    #[test]
    fn relaxed_at_rest_gives_no_force() {
        let m = QuasiLinearViscoelastic::new(
            ElasticResponse::Exponential,
            1500.0,
            Some(0.01),
            0.5,
            vec![[0.5, 0.1]],
        );
        let still = at(Vector3::zeros());
        assert_eq!(m.wrench(&still, 1e-3).force_world, Vector3::zeros());
        assert!(m.stored_energy(&still).abs() < 1e-18);
    }

    /// The declared tangent is the wrench's over the step, at the last deflection:
    /// radially ∂|F|/∂δ = `kₜ(x) (g∞ + Σ gᵢ (τᵢ/Δ)(1 − e^{−Δ/τᵢ}))` with the exponential
    /// response's `kₜ = k e^{x/δ₀}` (central differences, h = 1e-8 m at 6 mm against δ₀ = 1 cm:
    /// truncation ~(h/δ₀)², rounding ~1e-8 relative); the wrench does not depend on the
    /// velocity (∂F/∂v = 0), and none is declared.
    #[test]
    fn implicit_lateral_is_the_tangent_over_the_step() {
        let (k, l, g_inf) = (1500.0, 0.01, 0.4);
        let prony = [[0.4, 0.05], [0.2, 2.0]];
        let mut m = QuasiLinearViscoelastic::new(
            ElasticResponse::Exponential,
            k,
            Some(l),
            g_inf,
            prony.to_vec(),
        );
        let x = 0.006;
        // Loaded over a few steps, so the memory is not zero.
        for step in 1..=6 {
            m.advance(&at(Vector3::new(x * step as f64 / 6.0, 0.0, 0.0)), 1e-3);
        }
        let dt = 1e-3;
        let i = m.implicit_lateral(dt);
        let gains: f64 = prony
            .iter()
            .map(|[g, tau]| g * tau / dt * (1.0 - (-dt / tau).exp()))
            .sum();
        let closed = k * (x / l).exp() * (g_inf + gains);
        assert!(
            (i.stiffness - closed).abs() < 1e-12 * closed,
            "{}",
            i.stiffness
        );
        assert!(i.damping.abs() < 1e-18 && i.stiff_axis.is_none());
        let f = |x: f64, v: f64| {
            -m.wrench(
                &shaft(Vector3::new(x, 0.0, 0.0), Vector3::new(v, 0.0, 0.0)),
                dt,
            )
            .force_world
            .x
        };
        let h = 1e-8;
        let k_fd = (f(x + h, 0.0) - f(x - h, 0.0)) / (2.0 * h);
        assert!((k_fd - i.stiffness).abs() < 1e-5 * i.stiffness, "{k_fd}");
        assert!((f(x, 0.3) - f(x, -0.3)).abs() < 1e-15);
    }

    /// `reset` forgets the history: a wall relaxed at δ (held 3τ: `F ≈ (g∞ + g₁ e^{−3}) k δ`)
    /// becomes a fresh one, which meets δ with the instantaneous `k δ` again.
    #[test]
    fn reset_forgets_the_history() {
        let (k, x) = (2000.0, 0.003);
        let fresh =
            QuasiLinearViscoelastic::new(ElasticResponse::Linear, k, None, 0.5, vec![[0.5, 0.1]]);
        let mut m = fresh.clone();
        let d = at(Vector3::new(x, 0.0, 0.0));
        for _ in 0..300 {
            m.advance(&d, 1e-3);
        }
        let relaxed = now(&m, &d).norm();
        assert!(relaxed < (0.5 + 0.5 * (-2.9f64).exp()) * k * x, "{relaxed}");
        m.reset();
        assert_eq!(m, fresh);
        assert!((now(&m, &d).norm() - k * x).abs() < 1e-12);
        assert_eq!(now(&m, &at(Vector3::zeros())), Vector3::zeros());
    }

    proptest! {
        /// From rest, a deflection meets `Fₑ(|δ|) (g∞ + Σ gᵢ (τᵢ/Δ)(1 − e^{−Δ/τᵢ}))` over the
        /// coming step, straight back against δ.
        #[test]
        fn the_force_opposes_the_deflection(
            k in 1.0f64..1e4, l in 1e-3f64..0.02, g_inf in 0.0f64..1.0, tau in 1e-3f64..2.0,
            dt in 1e-4f64..1e-2, dx in -0.02f64..0.02, dy in -0.02f64..0.02,
        ) {
            let m = QuasiLinearViscoelastic::new(
                ElasticResponse::Exponential, k, Some(l), g_inf, vec![[1.0 - g_inf, tau]]);
            let d = Vector3::new(dx, dy, 0.0);
            let x = d.norm();
            prop_assume!(x > 1e-9);
            let f = m.wrench(&at(d), dt).force_world;
            let fe = k * l * (x / l).exp_m1();
            let expected = fe * (g_inf + (1.0 - g_inf) * tau / dt * (1.0 - (-dt / tau).exp()));
            prop_assert!(f.dot(&d) < 0.0);
            prop_assert!(f.cross(&d).norm() <= 1e-12 * f.norm() * x);
            prop_assert!((f.norm() - expected).abs() <= 1e-9 * expected);
        }

        /// With a linear response and one term this is the standard linear solid with
        /// `k∞ = g∞ k`, `k₁ = g₁ k` and the same τ (both exact for a deflection linear in time
        /// over each step): on a random piecewise-linear path the two agree to rounding.
        #[test]
        fn one_linear_term_is_the_standard_linear_solid(
            k in 1.0f64..1e4, g_inf in 0.0f64..1.0, tau in 1e-3f64..2.0,
            steps in proptest::collection::vec(
                (1e-4f64..0.02, -0.2f64..0.2, -0.2f64..0.2), 1..30),
        ) {
            let mut qlv = QuasiLinearViscoelastic::new(
                ElasticResponse::Linear, k, None, g_inf, vec![[1.0 - g_inf, tau]]);
            let mut sls = StandardLinearSolid::new(g_inf * k, (1.0 - g_inf) * k, tau);
            let mut d = Vector3::zeros();
            for (h, vx, vy) in steps {
                let v = Vector3::new(vx, vy, 0.0);
                d += v * h;
                let s = shaft(d, v);
                qlv.advance(&s, h);
                sls.advance(&s, h);
                let (a, b) = (now(&qlv, &s), sls.wrench(&s, 0.0).force_world);
                prop_assert!((a - b).norm() <= 1e-9 * (1.0 + k * d.norm()), "{a:?} vs {b:?}");
                let (ea, eb) = (qlv.stored_energy(&s), sls.stored_energy(&s));
                prop_assert!((ea - eb).abs() <= 1e-9 * (1e-12 + ea.abs()), "{ea} vs {eb}");
            }
        }
    }
}
