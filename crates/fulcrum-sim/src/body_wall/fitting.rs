//! How a lateral model is fitted to a force–deflection record (`fulcrum fit-wall`): each model
//! file that can be fitted declares a [`FitSpec`] beside its parameters, and the
//! `lateral_models!` line that names it marks it `fit`. The optimiser (in `fulcrum-experiments`)
//! moves unconstrained values `u`; each parameter's [`FitMap`] takes them to the model's range.

/// How one parameter follows the optimiser's unconstrained value `u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FitMap {
    /// The value itself (any sign).
    Free,
    /// `e^u`: a positive scale.
    Log,
    /// `lo + (hi − lo) / (1 + e^−u)`: a bounded value.
    Logistic {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
}

impl FitMap {
    /// The parameter at `u`, and its derivative with respect to `u`.
    pub fn natural(self, u: f64) -> (f64, f64) {
        match self {
            Self::Free => (u, 1.0),
            Self::Log => (u.exp(), u.exp()),
            Self::Logistic { lo, hi } => {
                let s = 1.0 / (1.0 + (-u).exp());
                if lo == 0.0 && hi == 1.0 {
                    (s, s * (1.0 - s))
                } else {
                    (lo + (hi - lo) * s, (hi - lo) * s * (1.0 - s))
                }
            }
        }
    }
}

/// One fitted parameter: its name in the model's table, its unit, its map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitParameter {
    /// As in the scene's table (`stiffness`).
    pub name: &'static str,
    /// Its unit as shown (`N/m`; empty for a pure number).
    pub unit: &'static str,
    /// How the optimiser moves it.
    pub map: FitMap,
}

impl FitParameter {
    /// A parameter the optimiser moves as it is (any sign).
    pub const fn free(name: &'static str, unit: &'static str) -> Self {
        Self {
            name,
            unit,
            map: FitMap::Free,
        }
    }

    /// A positive scale (the optimiser moves its log).
    pub const fn log(name: &'static str, unit: &'static str) -> Self {
        Self {
            name,
            unit,
            map: FitMap::Log,
        }
    }

    /// A value kept in `(lo, hi)` (the optimiser moves its logit).
    pub const fn logistic(name: &'static str, unit: &'static str, lo: f64, hi: f64) -> Self {
        Self {
            name,
            unit,
            map: FitMap::Logistic { lo, hi },
        }
    }
}

/// What a fit's starting point is made from: the record's shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordShape {
    /// `|Σ F δ / Σ δ²|`, at least 1, N/m: the secant stiffness through the origin.
    pub secant_stiffness: f64,
    /// Largest |deflection|, m.
    pub max_deflection: f64,
    /// Duration of the record, s (at least 1 ms).
    pub span: f64,
}

/// How a model is fitted: its parameters in order, where the optimiser starts, and the model at
/// natural parameter values. `M` is the registry's enum ([`super::LateralModel`]).
#[derive(Debug)]
pub struct FitSpec<M> {
    /// The parameters, in the order of `start` and `model`.
    pub parameters: &'static [FitParameter],
    /// The starting point, unconstrained (`u`, not the parameters).
    pub start: fn(&RecordShape) -> Vec<f64>,
    /// The model with these (natural) parameter values.
    pub model: fn(&[f64]) -> M,
}

impl<M> FitSpec<M> {
    /// The natural parameters at `u` and the derivative of each.
    pub fn natural(&self, u: &[f64]) -> (Vec<f64>, Vec<f64>) {
        self.parameters
            .iter()
            .zip(u)
            .map(|(p, &x)| p.map.natural(x))
            .unzip()
    }
}
