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
