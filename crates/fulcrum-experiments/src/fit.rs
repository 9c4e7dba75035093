//! `fulcrum fit-wall`: which body-wall model explains a measured (or probed) force–deflection
//! record, with which parameters. Nonlinear least squares by MINPACK's Levenberg–Marquardt (the
//! `levenberg-marquardt` crate) on the very model code the world runs: each candidate is a
//! [`LateralModel`] driven through the record's deflections, as `fulcrum probe-wall` drives it, so
//! a probe of a model fits back to its own parameters.

use crate::ExperimentError;
use fulcrum_sim::body_wall::{BodyWallSection, FitSpec, RecordShape, ShaftState};
use fulcrum_sim::scene::LateralModel;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, MinimizationReport};
use nalgebra::{Point3, Unit, Vector3};
use nalgebra_lm::{DMatrix, DVector, Dyn, Owned};

pub use fulcrum_sim::body_wall::record::{
    MAX_RECORD_BYTES, MAX_SAMPLES, MIN_SAMPLES, RecordError, Sample, decimate, read_record,
    read_record_from,
};

/// The record size a fit runs at first: a longer record is fitted on every k-th sample to this
/// size (seconds for the five models), and the parameters found start the fit of the whole
/// record, at its own rate (a few iterations from a close start), so that rate-dependent models
/// are not biased by the coarse spacing (times measured in docs/body-wall-models.md).
pub const COARSE_FIT_SAMPLES: usize = 20_000;

/// The patience of a fit from the data's start (Levenberg–Marquardt's budget of evaluations is
/// `patience · (parameters + 1)`).
const PATIENCE: usize = 400;

/// The patience of the whole-record fit after a coarse one (Levenberg–Marquardt's budget of
/// evaluations is `patience · (parameters + 1)`): from a close start it converges in a handful of
/// iterations; a fit that needs more reports that it did not converge, it does not run on.
const FULL_RATE_PATIENCE: usize = 10;

/// A candidate model: one of the registry's fittable lateral models
/// ([`LateralModel::fittable`]); how it is fitted is declared in its own file ([`FitSpec`]).
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    kind: &'static str,
    spec: &'static FitSpec<LateralModel>,
}

impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.kind == other.kind
    }
}
impl Eq for Candidate {}

impl Candidate {
    /// Every candidate, in the registry's order.
    pub fn all() -> Vec<Candidate> {
        LateralModel::fittable()
            .into_iter()
            .map(|(kind, spec)| Candidate { kind, spec })
            .collect()
    }

    /// The default of `fit-wall --models`: every candidate, comma-separated.
    pub fn default_list() -> String {
        Self::all()
            .iter()
            .map(|c| c.kind)
            .collect::<Vec<_>>()
            .join(",")
    }

    /// As on the command line (the scene's `kind`).
    pub fn name(self) -> &'static str {
        self.kind
    }

    /// Parses a name.
    pub fn parse(name: &str) -> Result<Self, ExperimentError> {
        let all = Self::all();
        all.iter()
            .copied()
            .find(|c| c.name() == name.trim())
            .ok_or_else(|| {
                let names: Vec<&str> = all.iter().map(|c| c.kind).collect();
                let requirement = match names.split_last() {
                    Some((last, rest)) if !rest.is_empty() => {
                        format!("{} or {last}", rest.join(", "))
                    }
                    _ => names.join(""),
                };
                ExperimentError::param("--models", name, &requirement)
            })
    }

    /// The parameters' names as in the scene's table, with their units.
    pub fn parameters(self) -> Vec<(&'static str, &'static str)> {
        self.spec
            .parameters
            .iter()
            .map(|p| (p.name, p.unit))
            .collect()
    }

    /// Natural parameters from the unconstrained ones the optimiser moves (logs of scales,
    /// logistic maps of bounded ones), and the derivative of each.
    fn natural(self, u: &[f64]) -> (Vec<f64>, Vec<f64>) {
        self.spec.natural(u)
    }

    /// The model with natural parameters `p`.
    pub fn model(self, p: &[f64]) -> LateralModel {
        (self.spec.model)(p)
    }

    /// A starting point from the data (unconstrained).
    fn start(self, s: &[Sample]) -> Vec<f64> {
        let (num, den) = s.iter().fold((0.0, 0.0), |(n, d), x| {
            (n + x.force * x.deflection, d + x.deflection * x.deflection)
        });
        let shape = RecordShape {
            secant_stiffness: (num / den).abs().max(1.0),
            max_deflection: s.iter().map(|x| x.deflection.abs()).fold(0.0, f64::max),
            span: match (s.first(), s.last()) {
                (Some(a), Some(b)) => (b.t - a.t).max(1e-3),
                _ => 1.0,
            },
        };
        (self.spec.start)(&shape)
    }
}

/// The force `model` gives on the record's motion (as `probe-wall` drives it).
pub fn predict(model: &LateralModel, samples: &[Sample]) -> Vec<f64> {
    let section = BodyWallSection {
        lateral: model.clone(),
        inclination: None,
        axial_friction: None,
        anisotropy: None,
    };
    let axis = -Vector3::z_axis();
    let mut wall = section.build(axis);
    let mut prev_t = samples.first().map_or(0.0, |s| s.t) - 1e-3;
    samples
        .iter()
        .map(|s| {
            let state = ShaftState {
                incision_world: Point3::origin(),
                incision_velocity_world: Vector3::zeros(),
                wrist_world: Point3::new(s.deflection, 0.0, 0.25),
                dir_world: Unit::new_unchecked(axis.into_inner()),
                crossing_velocity_world: Vector3::new(s.velocity, 0.0, 0.0),
                angular_velocity_world: Vector3::zeros(),
            };
            wall.advance(&state, (s.t - prev_t).max(1e-12));
            prev_t = s.t;
            -wall.wrench(&state, 0.0).force_world.x
        })
        .collect()
}

/// The scaled residual of a sample where the model gives no finite force (residuals are forces
/// over the record's largest, so a fit's are at most about 1).
const UNEVALUABLE: f64 = 1e6;

struct Problem<'a> {
    candidate: Candidate,
    samples: &'a [Sample],
    scale: f64,
    u: DVector<f64>,
}

impl<'a> Problem<'a> {
    fn new(candidate: Candidate, samples: &'a [Sample], scale: f64, u: DVector<f64>) -> Self {
        Self {
            candidate,
            samples,
            scale,
            u,
        }
    }

    /// Levenberg–Marquardt from `self.u`, within `patience · (parameters + 1)` evaluations.
    fn minimize(self, patience: usize) -> (Self, MinimizationReport<f64>) {
        LevenbergMarquardt::new()
            .with_patience(patience)
            .minimize(self)
    }

    fn residuals_at(&self, u: &[f64]) -> Option<DVector<f64>> {
        let (p, _) = self.candidate.natural(u);
        if !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        let f = predict(&self.candidate.model(&p), self.samples);
        let r = DVector::from_iterator(
            f.len(),
            f.iter()
                .zip(self.samples)
                .map(|(f, s)| (f - s.force) / self.scale),
        );
        r.iter().all(|v| v.is_finite()).then_some(r)
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, u: &DVector<f64>) {
        self.u.copy_from(u);
    }
    fn params(&self) -> DVector<f64> {
        self.u.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        // Where the model cannot be evaluated (a trial step into overflow), a residual far worse
        // than any fit: the optimiser rejects the step and shrinks its trust region. (`None`
        // would end the whole fit there, at the failed trial point.)
        Some(
            self.residuals_at(self.u.as_slice())
                .unwrap_or_else(|| DVector::from_element(self.samples.len(), UNEVALUABLE)),
        )
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // Forward differences: the models are evaluated by their own code, not differentiated.
        let r0 = self.residuals_at(self.u.as_slice())?;
        let mut j = DMatrix::zeros(r0.len(), self.u.len());
        for k in 0..self.u.len() {
            let mut u = self.u.as_slice().to_vec();
            let h = 1e-7 * u[k].abs().max(1.0);
            u[k] += h;
            let r = self.residuals_at(&u)?;
            j.set_column(k, &((r - &r0) / h));
        }
        Some(j)
    }
}

/// One model's fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The model.
    pub candidate: Candidate,
    /// Natural parameters, in [`Candidate::parameters`] order.
    pub params: Vec<f64>,
    /// Their standard errors (from the Jacobian at the optimum; `None` where it is singular, a
    /// parameter the data do not determine).
    pub std_errors: Vec<Option<f64>>,
    /// RMS residual, N.
    pub rms: f64,
    /// Akaike's information criterion, `n ln(RSS/n) + 2p`.
    pub aic: f64,
    /// Bayesian information criterion, `n ln(RSS/n) + p ln n`.
    pub bic: f64,
    /// Did the optimiser report convergence?
    pub converged: bool,
}

impl Fit {
    /// The fitted `[body_wall]` section as TOML, written by the scene schema itself (so it reads
    /// back as exactly this model; a damping the noise drove below 0 is written as 0).
    pub fn toml(&self) -> String {
        #[derive(serde::Serialize)]
        struct Scene<'a> {
            body_wall: &'a BodyWallSection,
        }
        let params = self.section_params();
        let section = BodyWallSection {
            lateral: self.candidate.model(&params),
            inclination: None,
            axial_friction: None,
            anisotropy: None,
        };
        match toml::to_string(&Scene {
            body_wall: &section,
        }) {
            Ok(text) => text,
            // The schema serialises every model; failing here would be a broken invariant.
            Err(e) => format!("# (not written: {e})\n"),
        }
    }
}

/// Fits `candidate` to `samples` (from [`read_record`]); an error says why the model could not be
/// evaluated (no finite prediction anywhere the optimiser went). A record longer than
/// [`COARSE_FIT_SAMPLES`] is fitted coarse first (every k-th sample), then whole from there.
pub fn fit(candidate: Candidate, samples: &[Sample]) -> Result<Fit, String> {
    let scale = samples
        .iter()
        .map(|s| s.force.abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    let u0 = DVector::from_vec(candidate.start(samples));
    let (u_start, patience) = if samples.len() > COARSE_FIT_SAMPLES {
        let (coarse, _) = decimate(samples, COARSE_FIT_SAMPLES);
        let (found, _) = Problem::new(candidate, &coarse, scale, u0.clone()).minimize(PATIENCE);
        // The coarse optimum starts the whole fit where it is the better start (it should
        // always be; a model the coarse spacing cannot evaluate keeps the data's start).
        let whole = Problem::new(candidate, samples, scale, u0);
        let cost = |u: &DVector<f64>| {
            whole
                .residuals_at(u.as_slice())
                .map_or(f64::INFINITY, |r| r.norm_squared())
        };
        let start = if cost(&found.u) <= cost(&whole.u) {
            found.u
        } else {
            whole.u
        };
        (start, FULL_RATE_PATIENCE)
    } else {
        (u0, PATIENCE)
    };
    let (problem, report) = Problem::new(candidate, samples, scale, u_start).minimize(patience);
    let n = samples.len() as f64;
    let np = problem.u.len();
    let (params, dp) = candidate.natural(problem.u.as_slice());
    let Some(r) = problem.residuals_at(problem.u.as_slice()) else {
        return Err(format!(
            "{}: no finite prediction at the parameters the optimiser reached: the model cannot be evaluated on this record",
            candidate.name(),
        ));
    };
    let rss = r.norm_squared() * scale * scale;
    let std_errors = match (problem.jacobian(), n > np as f64) {
        (Some(j), true) => {
            let s2 = rss / (scale * scale) / (n - np as f64);
            match (j.transpose() * &j).try_inverse() {
                Some(c) => (0..np)
                    .map(|k| {
                        let se = (c[(k, k)] * s2).sqrt() * dp[k].abs();
                        // 0 with residuals left is not a measurement: the data do not
                        // determine the parameter (its map saturated, its column vanished);
                        // 0 of an exact fit (no residual) is.
                        (se.is_finite() && (se > 0.0 || s2 == 0.0)).then_some(se)
                    })
                    .collect(),
                None => vec![None; np],
            }
        }
        _ => vec![None; np],
    };
    // A perfect fit has RSS 0: the criteria then take the floor of f64 (they rank, not measure).
    let ln_sigma2 = (rss / n).max(1e-300).ln();
    let fitted = Fit {
        candidate,
        params,
        std_errors,
        rms: (rss / n).sqrt(),
        aic: n * ln_sigma2 + 2.0 * np as f64,
        bic: n * ln_sigma2 + np as f64 * n.ln(),
        converged: report.termination.was_successful(),
    };
    fitted.check()?;
    Ok(fitted)
}

impl Fit {
    /// A fit is reported only if it is one: finite statistics, and parameters the model accepts
    /// (the section written is what a scene would load). An error says which and why.
    fn check(&self) -> Result<(), String> {
        let name = self.candidate.name();
        if !(self.rms.is_finite() && self.aic.is_finite() && self.bic.is_finite()) {
            return Err(format!(
                "{name}: the fit's statistics are not finite (RMS {}, AIC {}): forces or deflections out of any physical range",
                fulcrum_sim::scene::number_text(self.rms),
                fulcrum_sim::scene::number_text(self.aic)
            ));
        }
        // A negative damping within two standard errors of 0 is noise, written as 0; beyond,
        // the record has a negative damping (energy from nowhere) that no section can hold.
        for (((pname, unit), p), se) in self
            .candidate
            .parameters()
            .iter()
            .zip(&self.params)
            .zip(&self.std_errors)
        {
            if *pname == "damping" && *p < 0.0 && se.is_none_or(|se| -p > 2.0 * se) {
                return Err(format!(
                    "{name}: the fitted damping = {} {unit} is negative beyond its noise (standard error {}): the record gains energy as this model, which a body wall cannot",
                    fulcrum_sim::scene::number_text(*p),
                    se.map_or("undetermined".into(), fulcrum_sim::scene::number_text)
                ));
            }
        }
        let params = self.section_params();
        if let Err(e) = self.candidate.model(&params).validate() {
            return Err(format!(
                "{name}: the fitted {} = {} leaves the model's range (it must be {}): the record does not behave as this model",
                e.field,
                fulcrum_sim::scene::number_text(e.value),
                e.requirement
            ));
        }
        Ok(())
    }

    /// The parameters as written in the section: a damping the noise drove below 0 (within two
    /// standard errors: [`Fit::check`] refuses more) is 0.
    fn section_params(&self) -> Vec<f64> {
        self.candidate
            .parameters()
            .iter()
            .zip(&self.params)
            .map(|((name, _), p)| if *name == "damping" { p.max(0.0) } else { *p })
            .collect()
    }
}
