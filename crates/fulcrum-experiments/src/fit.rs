//! `fulcrum fit-wall`: which body-wall model explains a measured (or probed) force–deflection
//! record, with which parameters. Nonlinear least squares by MINPACK's Levenberg–Marquardt (the
//! `levenberg-marquardt` crate) on the very model code the world runs: each candidate is a
//! [`LateralModel`] driven through the record's deflections, as `fulcrum probe-wall` drives it, so
//! a probe of a model fits back to its own parameters.

use crate::ExperimentError;
use fulcrum_sim::body_wall::{BodyWallSection, FitSpec, RecordShape, ShaftState};
use fulcrum_sim::scene::LateralModel;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{Point3, Unit, Vector3};
use nalgebra_lm::{DMatrix, DVector, Dyn, Owned};
use std::path::Path;

/// One sample of a record: time, deflection, its rate, force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// s.
    pub t: f64,
    /// m.
    pub deflection: f64,
    /// m/s.
    pub velocity: f64,
    /// N (positive: pushing back against the deflection).
    pub force: f64,
}

/// The fewest samples a fit takes, and the most.
pub const MIN_SAMPLES: usize = 10;
/// The most samples read (1000 s at 1 kHz): each model's Jacobian holds samples × parameters.
pub const MAX_SAMPLES: usize = 1_000_000;

/// A record size that five models fit in seconds (about 2 s here for 20 000 samples):
/// `fit-wall --max-samples` decimates a longer record to it on request (every k-th sample,
/// velocities taken from the whole record first).
pub const DEFAULT_MAX_FIT_SAMPLES: usize = 20_000;

/// Every `k`-th sample (the first kept), with `k` the smallest stride that leaves at most `max`;
/// returns the samples and `k` (1: the record as it is).
pub fn decimate(samples: Vec<Sample>, max: usize) -> (Vec<Sample>, usize) {
    let max = max.max(MIN_SAMPLES);
    if samples.len() <= max {
        return (samples, 1);
    }
    let stride = samples.len().div_ceil(max);
    (samples.into_iter().step_by(stride).collect(), stride)
}

/// Reads `t, deflection, force` (and `velocity`, else derived by central differences); an error
/// names the file and line. Refuses too few points, no motion, time not increasing.
pub fn read_record(path: &Path) -> Result<Vec<Sample>, ExperimentError> {
    let file = std::fs::File::open(path).map_err(ExperimentError::io(path))?;
    read_record_from(file, path)
}

/// The most bytes a record may have (1 million rows of four long numbers fit in 100 MB): the cap
/// counts bytes read, so a device that never ends (`/dev/zero`) is refused, not read forever.
pub const MAX_RECORD_BYTES: u64 = 256 << 20;

/// A reader that fails once more than `cap` bytes came (not merely as many).
struct Capped<R> {
    inner: R,
    left: u64,
    cap: u64,
}

impl<R: std::io::Read> std::io::Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.left == 0 {
            // At the cap: the end of the input, or too much of it.
            let mut one = [0u8; 1];
            return match self.inner.read(&mut one)? {
                0 => Ok(0),
                _ => Err(std::io::Error::other(format!(
                    "more than {} bytes: a record of at most 1 million rows (is this a device or \
                     a stream that never ends?)",
                    self.cap
                ))),
            };
        }
        let n = buf
            .len()
            .min(usize::try_from(self.left).unwrap_or(usize::MAX));
        let got = self.inner.read(&mut buf[..n])?;
        self.left -= got as u64;
        Ok(got)
    }
}

/// [`read_record`] from any reader; `path` names it in errors.
pub fn read_record_from(
    input: impl std::io::Read,
    path: &Path,
) -> Result<Vec<Sample>, ExperimentError> {
    read_capped(input, path, MAX_RECORD_BYTES)
}

fn read_capped(
    input: impl std::io::Read,
    path: &Path,
    cap: u64,
) -> Result<Vec<Sample>, ExperimentError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(Capped {
            inner: input,
            left: cap,
            cap,
        });
    let header = crate::writers::csv_header(&mut reader, path)?;
    let col = |c: &str| crate::scene_sweep::column(path, &header, c);
    let (ct, cd, cf) = (col("t")?, col("deflection")?, col("force")?);
    let cv = header.iter().position(|h| h == "velocity");
    let mut rows: Vec<(f64, f64, Option<f64>, f64)> = Vec::new();
    for record in reader.records() {
        let record = record.map_err(ExperimentError::csv(path))?;
        let line = record.position().map_or(0, |p| p.line());
        let num = |c: usize, name: &str| -> Result<f64, ExperimentError> {
            let text = record.get(c).unwrap_or("");
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(ExperimentError::NotANumber {
                    path: path.to_owned(),
                    line,
                    column: name.into(),
                    value: text.into(),
                }),
            }
        };
        let t = num(ct, "t")?;
        if let Some(&(prev, ..)) = rows.last()
            && !(t > prev)
        {
            return Err(ExperimentError::param(
                &format!("{}:{line}", path.display()),
                format!("t = {t} after {prev}"),
                "increasing times",
            ));
        }
        let v = cv.map(|c| num(c, "velocity")).transpose()?;
        rows.push((t, num(cd, "deflection")?, v, num(cf, "force")?));
        if rows.len() > MAX_SAMPLES {
            return Err(ExperimentError::param(
                &path.display().to_string(),
                format!("more than {MAX_SAMPLES} rows"),
                "a record of at most 1 million rows",
            ));
        }
    }
    let samples = with_velocity(&rows);
    check_record(path, &samples)?;
    Ok(samples)
}

/// Samples with their velocity: as given, or by central differences (one-sided at the ends).
fn with_velocity(rows: &[(f64, f64, Option<f64>, f64)]) -> Vec<Sample> {
    let n = rows.len();
    (0..n)
        .map(|k| {
            let (t, d, v, f) = rows[k];
            let derived = || {
                let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
                if a == b {
                    0.0
                } else {
                    (rows[b].1 - rows[a].1) / (rows[b].0 - rows[a].0)
                }
            };
            Sample {
                t,
                deflection: d,
                velocity: v.unwrap_or_else(derived),
                force: f,
            }
        })
        .collect()
}

fn check_record(path: &Path, s: &[Sample]) -> Result<(), ExperimentError> {
    let name = path.display().to_string();
    if s.len() < MIN_SAMPLES {
        return Err(ExperimentError::param(
            &name,
            format!("{} rows", s.len()),
            "at least 10 rows of t, deflection, force",
        ));
    }
    let (lo, hi) = s.iter().fold((f64::MAX, f64::MIN), |(lo, hi), x| {
        (lo.min(x.deflection), hi.max(x.deflection))
    });
    if !(hi - lo > 1e-9) {
        return Err(ExperimentError::param(
            &name,
            format!("deflection from {lo} to {hi} m"),
            "a record with motion (the deflection must vary)",
        ));
    }
    if s.iter().all(|x| x.force == 0.0) {
        return Err(ExperimentError::param(
            &name,
            "force 0 throughout",
            "a record with force",
        ));
    }
    // The convention: the force pushes back against the deflection (positive with it). A record
    // whose force goes along the deflection on the whole would fit a negative stiffness.
    let work: f64 = s.iter().map(|x| x.force * x.deflection).sum();
    if !work.is_finite() {
        return Err(ExperimentError::param(
            &name,
            format!(
                "Σ force × deflection = {}",
                fulcrum_sim::scene::number_text(work)
            ),
            "finite (forces and deflections of a physical record)",
        ));
    }
    if work < 0.0 {
        return Err(ExperimentError::param(
            &name,
            format!(
                "Σ force × deflection = {} N·m",
                fulcrum_sim::scene::number_text(work)
            ),
            "positive: the force column is the wall's force pushing back against the deflection (positive with a positive deflection); this record has the opposite sign convention — negate its force column",
        ));
    }
    Ok(())
}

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

struct Problem<'a> {
    candidate: Candidate,
    samples: &'a [Sample],
    scale: f64,
    u: DVector<f64>,
}

impl Problem<'_> {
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
        self.residuals_at(self.u.as_slice())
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
/// evaluated (no finite prediction anywhere the optimiser went).
pub fn fit(candidate: Candidate, samples: &[Sample]) -> Result<Fit, String> {
    let scale = samples
        .iter()
        .map(|s| s.force.abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    let u0 = candidate.start(samples);
    let problem = Problem {
        candidate,
        samples,
        scale,
        u: DVector::from_vec(u0),
    };
    let (problem, report) = LevenbergMarquardt::new()
        .with_patience(400)
        .minimize(problem);
    let n = samples.len() as f64;
    let np = problem.u.len();
    let (params, dp) = candidate.natural(problem.u.as_slice());
    let Some(r) = problem.residuals() else {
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

    /// The parameters as written in the section: a damping the noise drove below 0 is 0.
    fn section_params(&self) -> Vec<f64> {
        self.candidate
            .parameters()
            .iter()
            .zip(&self.params)
            .map(|((name, _), p)| if *name == "damping" { p.max(0.0) } else { *p })
            .collect()
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_long_record_is_decimated_to_at_most_the_maximum_keeping_the_first_sample() {
        let record: Vec<Sample> = (0..1_000_001)
            .map(|k| Sample {
                t: k as f64 * 1e-3,
                deflection: 0.0,
                velocity: 0.0,
                force: 0.0,
            })
            .collect();
        let (kept, stride) = decimate(record.clone(), 20_000);
        assert_eq!(stride, 51);
        assert!(
            kept.len() <= 20_000 && kept.len() > 19_000,
            "{}",
            kept.len()
        );
        assert_eq!(kept[0], record[0]);
        assert_eq!(kept[1], record[51]);
        let (same, stride) = decimate(record[..100].to_vec(), 20_000);
        assert_eq!((same.len(), stride), (100, 1));
    }

    use super::*;

    #[test]
    fn a_record_that_never_ends_is_refused_by_the_bytes_read() {
        // `/dev/zero` reports a size of 0; what counts is what is read.
        let e =
            read_capped(std::io::repeat(0), Path::new("/dev/zero"), 1 << 16).expect_err("refused");
        let text = fulcrum_sim::error_chain(&e);
        assert!(
            text.contains("/dev/zero") && text.contains("more than 65536 bytes"),
            "{text}"
        );
        // A record of exactly the cap is read whole.
        let rows: String = (0..20)
            .map(|k| {
                format!(
                    "{},{},{}\n",
                    k as f64 * 1e-3,
                    k as f64 * 1e-4,
                    k as f64 * 0.2
                )
            })
            .collect();
        let text = format!("t,deflection,force\n{rows}");
        let n = text.len() as u64;
        let samples = read_capped(text.as_bytes(), Path::new("r.csv"), n).expect("reads");
        assert_eq!(samples.len(), 20);
        assert!(read_capped(text.as_bytes(), Path::new("r.csv"), n - 1).is_err());
    }
}
