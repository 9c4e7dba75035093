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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body_wall::{
        ElasticResponse, ExponentialStiffening, HuntCrossley, LateralModel, LinearSpringDamper,
        QuasiLinearViscoelastic, ShaftState, StandardLinearSolid,
    };
    use nalgebra::{DMatrix, DVector, Point3, Unit, Vector3};

    /// Each map's value and derivative in closed form, and the derivative is the value's
    /// (central differences, h = 1e-6: truncation ~h² relative on these smooth maps).
    #[test]
    fn maps_and_their_derivatives() {
        let logistic = |lo: f64, hi: f64, u: f64| lo + (hi - lo) / (1.0 + (-u).exp());
        for u in [-3.0, -0.4, 0.0, 0.7, 2.5] {
            assert_eq!(FitMap::Free.natural(u), (u, 1.0));
            let (p, dp) = FitMap::Log.natural(u);
            assert!((p - f64::exp(u)).abs() < 1e-15 * p && (dp - p).abs() < 1e-15 * p);
            for (lo, hi) in [(0.0, 1.0), (1.0, 4.0), (-2.0, 0.5)] {
                let map = FitMap::Logistic { lo, hi };
                let (p, dp) = map.natural(u);
                assert!(
                    (p - logistic(lo, hi, u)).abs() < 1e-15,
                    "{lo}..{hi} at {u}: {p}"
                );
                assert!(p > lo && p < hi);
                let h = 1e-6;
                let fd = (map.natural(u + h).0 - map.natural(u - h).0) / (2.0 * h);
                assert!(
                    (dp - fd).abs() < 1e-8 * (hi - lo),
                    "{lo}..{hi} at {u}: {dp} vs {fd}"
                );
            }
        }
        // The midpoint at u = 0, the bounds far out.
        let map = FitMap::Logistic { lo: 1.0, hi: 4.0 };
        assert!((map.natural(0.0).0 - 2.5).abs() < 1e-15);
        assert!((map.natural(-40.0).0 - 1.0).abs() < 1e-12);
        assert!((map.natural(40.0).0 - 4.0).abs() < 1e-12);
        // The n = 1.5 start of Hunt–Crossley: the logit of 1/6 is −ln 5.
        assert!((map.natural(-(5f64).ln()).0 - 1.5).abs() < 1e-15);
    }

    /// A spec's `natural` maps each value with its own parameter's map, in order.
    #[test]
    fn spec_natural_maps_each_parameter_with_its_own_map() {
        const PARAMETERS: &[FitParameter] = &[
            FitParameter::free("a", ""),
            FitParameter::log("b", "m"),
            FitParameter::logistic("c", "", 1.0, 4.0),
        ];
        let spec: FitSpec<()> = FitSpec {
            parameters: PARAMETERS,
            start: |_| vec![0.0; 3],
            model: |_| (),
        };
        let (p, dp) = spec.natural(&[-0.5, 2.0, 0.0]);
        assert_eq!(p.len(), 3);
        assert!((p[0] + 0.5).abs() < 1e-15 && (dp[0] - 1.0).abs() < 1e-15);
        assert!((p[1] - 2f64.exp()).abs() < 1e-14 && (dp[1] - 2f64.exp()).abs() < 1e-14);
        // Logistic at 0: the midpoint, slope (hi − lo)/4.
        assert!((p[2] - 2.5).abs() < 1e-15 && (dp[2] - 0.75).abs() < 1e-15);
        assert_eq!(spec.parameters[1].unit, "m");
    }

    /// A record sampled every 5 ms for 2 s: two sines (0.7 and 3.1 Hz, 3 and 1.5 mm), so that
    /// both the elastic curve and the rate dependence are seen. `(t, deflection, velocity)`.
    fn motion() -> Vec<(f64, f64, f64)> {
        let (w1, w2) = (
            2.0 * std::f64::consts::PI * 0.7,
            2.0 * std::f64::consts::PI * 3.1,
        );
        (0..400)
            .map(|k| {
                let t = k as f64 * 0.005;
                let x = 0.003 * (w1 * t).sin() + 0.0015 * (w2 * t).sin();
                let v = 0.003 * w1 * (w1 * t).cos() + 0.0015 * w2 * (w2 * t).cos();
                (t, x, v)
            })
            .collect()
    }

    /// The force pushing back, as `fulcrum probe-wall` drives a wall: a vertical shaft
    /// deflected along x, each sample advanced over the time since the last, then read.
    fn drive(model: &LateralModel, motion: &[(f64, f64, f64)]) -> Vec<f64> {
        let mut wall = model.build();
        let mut prev = motion[0].0 - 1e-3;
        motion
            .iter()
            .map(|&(t, x, v)| {
                let s = ShaftState {
                    incision_world: Point3::origin(),
                    incision_velocity_world: Vector3::zeros(),
                    wrist_world: Point3::new(x, 0.0, 0.25),
                    dir_world: Unit::new_normalize(-Vector3::z()),
                    crossing_velocity_world: Vector3::new(v, 0.0, 0.0),
                    angular_velocity_world: Vector3::zeros(),
                };
                wall.advance(&s, t - prev);
                prev = t;
                -wall.wrench(&s, 0.0).force_world.x
            })
            .collect()
    }

    /// Levenberg–Marquardt on the unconstrained `u` (forward-difference Jacobian, Marquardt's
    /// diagonal scaling), from the spec's own start: the natural parameters at the end.
    fn fit(spec: &FitSpec<LateralModel>, motion: &[(f64, f64, f64)], force: &[f64]) -> Vec<f64> {
        let scale = force.iter().fold(0.0f64, |m, f| m.max(f.abs()));
        let residuals = |u: &[f64]| -> Option<DVector<f64>> {
            let (p, _) = spec.natural(u);
            let f = drive(&(spec.model)(&p), motion);
            let r =
                DVector::from_iterator(f.len(), f.iter().zip(force).map(|(f, d)| (f - d) / scale));
            r.iter().all(|v| v.is_finite()).then_some(r)
        };
        let (num, den) = motion
            .iter()
            .zip(force)
            .fold((0.0, 0.0), |(n, d), (&(_, x, _), f)| (n + f * x, d + x * x));
        let shape = RecordShape {
            secant_stiffness: (num / den).abs().max(1.0),
            max_deflection: motion.iter().fold(0.0f64, |m, &(_, x, _)| m.max(x.abs())),
            span: motion[motion.len() - 1].0 - motion[0].0,
        };
        let mut u = DVector::from_vec((spec.start)(&shape));
        assert_eq!(u.len(), spec.parameters.len());
        let mut r = residuals(u.as_slice()).expect("the start can be evaluated");
        let mut mu = 1e-3;
        for _ in 0..400 {
            let cost = r.norm_squared();
            if cost < 1e-26 {
                break;
            }
            let mut j = DMatrix::zeros(r.len(), u.len());
            for k in 0..u.len() {
                let mut up = u.clone();
                let h = 1e-7 * u[k].abs().max(1.0);
                up[k] += h;
                let rp = residuals(up.as_slice()).expect("a finite Jacobian");
                j.set_column(k, &((rp - &r) / h));
            }
            let jtj = j.transpose() * &j;
            let g = j.transpose() * &r;
            loop {
                let mut a = jtj.clone();
                for k in 0..u.len() {
                    a[(k, k)] += mu * jtj[(k, k)].max(1e-12);
                }
                let step = a.lu().solve(&(-&g)).expect("a regular system");
                let trial = &u + step;
                match residuals(trial.as_slice()) {
                    Some(rt) if rt.norm_squared() < cost => {
                        u = trial;
                        r = rt;
                        mu = (mu * 0.3).max(1e-12);
                        break;
                    }
                    _ => {
                        mu *= 10.0;
                        if mu > 1e12 {
                            return spec.natural(u.as_slice()).0;
                        }
                    }
                }
            }
        }
        spec.natural(u.as_slice()).0
    }

    /// Every fittable model, fitted to a noiseless record made by the model itself (built
    /// directly, not through the spec), recovers its parameters from the spec's start: the
    /// spec's parameter order, maps, start and model agree with the model. Tolerance 1e-5
    /// relative: the data are exact, so the optimum is the truth and the optimiser stops at
    /// a residual of 1e-13 of the largest force, leaving the parameters correct far below it
    /// for these well-excited records.
    #[test]
    fn each_fittable_model_recovers_its_parameters_from_its_own_record() {
        let motion = motion();
        for (kind, spec) in LateralModel::fittable() {
            let (model, names, truth): (LateralModel, &[&str], Vec<f64>) = match kind {
                "linear" => (
                    LateralModel::Linear(LinearSpringDamper {
                        stiffness: 2000.0,
                        damping: 5.0,
                    }),
                    &["stiffness", "damping"],
                    vec![2000.0, 5.0],
                ),
                "exponential" => (
                    LateralModel::Exponential(ExponentialStiffening {
                        stiffness: 1500.0,
                        length: 0.003,
                        damping: 8.0,
                    }),
                    &["stiffness", "length", "damping"],
                    vec![1500.0, 0.003, 8.0],
                ),
                "standard-linear-solid" => (
                    LateralModel::StandardLinearSolid(StandardLinearSolid::new(
                        800.0, 1500.0, 0.15,
                    )),
                    &[
                        "stiffness_equilibrium",
                        "stiffness_maxwell",
                        "relaxation_time",
                    ],
                    vec![800.0, 1500.0, 0.15],
                ),
                "hunt-crossley" => (
                    LateralModel::HuntCrossley(HuntCrossley::new(2e5, 2.0, 2e5)),
                    &["stiffness", "exponent", "damping"],
                    vec![2e5, 2.0, 2e5],
                ),
                "quasi-linear-viscoelastic" => (
                    LateralModel::QuasiLinearViscoelastic(QuasiLinearViscoelastic::new(
                        ElasticResponse::Exponential,
                        1500.0,
                        Some(0.004),
                        0.4,
                        vec![[0.6, 0.3]],
                    )),
                    &["stiffness", "length", "g_infinity", "relaxation_time"],
                    vec![1500.0, 0.004, 0.4, 0.3],
                ),
                other => panic!("no synthetic record for the fittable kind `{other}`: add one"),
            };
            let found: Vec<&str> = spec.parameters.iter().map(|p| p.name).collect();
            assert_eq!(found, names, "{kind}");
            assert_eq!(model.validate(), Ok(()), "{kind}");
            let force = drive(&model, &motion);
            let fitted = fit(spec, &motion, &force);
            for ((name, want), got) in names.iter().zip(&truth).zip(&fitted) {
                assert!(
                    (got - want).abs() < 1e-5 * want.abs(),
                    "{kind}.{name}: fitted {got}, made with {want}"
                );
            }
            // And the fitted model is the one the record was made with.
            let refit = drive(&(spec.model)(&fitted), &motion);
            let worst = refit
                .iter()
                .zip(&force)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(worst < 1e-6, "{kind}: residual {worst} N");
        }
    }
}
