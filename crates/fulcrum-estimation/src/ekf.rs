//! The Extended Kalman Filter of eqs. 1–8.

use crate::angles::{AngleFrame, alt_azimuth, alt_azimuth_jacobian, frame_centred_on};
use crate::error::{ParamError, non_negative, positive};
use crate::linalg::{cholesky_lower, solve_lower, solve_lower_transposed};
use crate::{FulcrumEstimator, Measurement, Rejection, UpdateOutcome};
use nalgebra::{Matrix2x3, Matrix3, Point3, Rotation3, SMatrix, SVector, Vector3};

type Vector5 = SVector<f64, 5>;
type Vector6 = SVector<f64, 6>;
type Matrix6 = SMatrix<f64, 6, 6>;
type Matrix5 = SMatrix<f64, 5, 5>;
type Matrix5x6 = SMatrix<f64, 5, 6>;
type Matrix6x5 = SMatrix<f64, 6, 5>;

/// How the covariance is updated after a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CovarianceUpdate {
    /// `P = (I − KH) P (I − KH)ᵀ + K R Kᵀ`: stays positive semi-definite under rounding
    /// (default).
    #[default]
    Joseph,
    /// `P = (I − KH) P`: cheaper, the textbook form.
    Standard,
}

/// Where the fulcrum estimate starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitialFulcrum {
    /// On the first measured axis, this far from the wrist, m (default: 0.15 m).
    AlongFirstAxis {
        /// Distance from the wrist along the first measured direction, m.
        depth: f64,
    },
    /// A given point in the world frame, m.
    At(Point3<f64>),
}

/// Parameters of [`FulcrumEkf`], all SI. Process noises are random-walk intensities: over a step
/// of `dt` seconds the state's standard deviation grows by `std·√dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EkfParams {
    /// Random-walk intensity of the wrist position, m/√s (default: 0.05). Large: the wrist
    /// moves freely and is measured directly.
    pub wrist_process_std: f64,
    /// Random-walk intensity of the fulcrum, m/√s (default: 1e-4). Small: it sets how fast the
    /// estimate follows a moving fulcrum.
    pub fulcrum_process_std: f64,
    /// Standard deviation of the measured wrist position, m (default: 1e-5, encoders in the µm
    /// range).
    pub wrist_measurement_std: f64,
    /// Standard deviation σα of the measured altitude, rad (default: 0.2° as the paper measured).
    /// The azimuth's is σα / cos α (eq. 8).
    pub angle_measurement_std: f64,
    /// Initial fulcrum estimate (default: 0.15 m along the first axis).
    pub initial_fulcrum: InitialFulcrum,
    /// Initial standard deviation of each fulcrum coordinate, m (default: 0.1).
    pub initial_fulcrum_std: f64,
    /// Initial standard deviation of each wrist coordinate, m (default: 1e-3).
    pub initial_wrist_std: f64,
    /// Frame in which α and β are taken (default: [`AngleFrame::Recentring`] at 60°).
    pub frame: AngleFrame,
    /// Covariance update form (default: Joseph).
    pub covariance_update: CovarianceUpdate,
    /// Optional gate on the normalised innovation squared (χ², 5 degrees of freedom): a
    /// measurement whose NIS exceeds it is rejected as an outlier (default: none).
    pub nis_gate: Option<f64>,
}

/// Default altitude noise σα, degrees: the potentiometer noise the paper measured (Sec. V-D).
pub const DEFAULT_ANGLE_STD_DEG: f64 = 0.2;

/// Default initial fulcrum depth along the first measured axis, m.
pub const DEFAULT_INITIAL_FULCRUM_DEPTH: f64 = 0.15;

impl Default for EkfParams {
    fn default() -> Self {
        Self {
            wrist_process_std: 0.05,
            fulcrum_process_std: 1e-4,
            wrist_measurement_std: 1e-5,
            angle_measurement_std: DEFAULT_ANGLE_STD_DEG.to_radians(),
            initial_fulcrum: InitialFulcrum::AlongFirstAxis {
                depth: DEFAULT_INITIAL_FULCRUM_DEPTH,
            },
            initial_fulcrum_std: 0.1,
            initial_wrist_std: 1e-3,
            frame: AngleFrame::default(),
            covariance_update: CovarianceUpdate::Joseph,
            nis_gate: None,
        }
    }
}

impl EkfParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), ParamError> {
        non_negative("wrist_process_std", self.wrist_process_std)?;
        non_negative("fulcrum_process_std", self.fulcrum_process_std)?;
        positive("wrist_measurement_std", self.wrist_measurement_std)?;
        positive("angle_measurement_std", self.angle_measurement_std)?;
        positive("initial_fulcrum_std", self.initial_fulcrum_std)?;
        positive("initial_wrist_std", self.initial_wrist_std)?;
        match self.initial_fulcrum {
            InitialFulcrum::AlongFirstAxis { depth } => positive("initial_fulcrum.depth", depth)?,
            InitialFulcrum::At(p) => {
                for v in p.coords.iter() {
                    if !v.is_finite() {
                        return Err(ParamError::OutOfRange {
                            field: "initial_fulcrum",
                            value: *v,
                            requirement: "finite",
                        });
                    }
                }
            }
        }
        if let AngleFrame::Recentring { max_deviation } = self.frame
            && !(max_deviation > 0.0 && max_deviation < std::f64::consts::FRAC_PI_2)
        {
            return Err(ParamError::OutOfRange {
                field: "frame.max_deviation",
                value: max_deviation,
                requirement: "in (0, π/2) rad",
            });
        }
        if let Some(g) = self.nis_gate {
            positive("nis_gate", g)?;
        }
        Ok(())
    }
}

/// Mean and covariance of the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    /// `[p; f]` in the world frame.
    x: Vector6,
    p: Matrix6,
    t: f64,
}

/// The paper's EKF (eqs. 1–8) with state `[p; f]` (wrist, fulcrum), random-walk prediction and
/// measurement `[p~, α~, β~]`.
///
/// ```
/// use fulcrum_estimation::{EkfParams, FulcrumEkf, FulcrumEstimator, Measurement};
/// use nalgebra::{Point3, Vector3};
/// let mut ekf = FulcrumEkf::new(EkfParams::default()).unwrap();
/// let f = Point3::new(0.0, 0.0, 0.0);
/// for k in 0..2000 {
///     let t = k as f64 * 1e-3;
///     let phase = std::f64::consts::PI * t; // one revolution every 2 s
///     let p = Point3::new(0.075 * phase.cos(), 0.075 * phase.sin(), 0.25);
///     ekf.update(&Measurement::new(t, p, f - p).unwrap());
/// }
/// assert!((ekf.fulcrum_world().unwrap() - f).norm() < 1e-3);
/// ```
#[derive(Debug, Clone)]
pub struct FulcrumEkf {
    params: EkfParams,
    state: Option<State>,
    frame_from_world: Rotation3<f64>,
    /// cos of the recentring frame's largest deviation (computed once).
    recentre_below_cos: f64,
    recentrings: u64,
    last_nis: f64,
}

/// The angle residuals `(α~ − α, β~ − β)` of eq. 7, wrapped to [−π, π], from the measured
/// direction `i` and the predicted `d`, both in the angle frame.
///
/// Each is computed as one `atan2` of the cross and dot products of the two angles' unit
/// vectors, which *is* the difference wrapped to (−π, π]: α lives in the (ρ, z) half-plane,
/// β in the (x, y) plane. It equals `wrap_angle(α~ − α)` (tested) at half the `atan2` calls.
pub fn angle_residuals(i_frame: &Vector3<f64>, d_frame: &Vector3<f64>) -> (f64, f64) {
    let rho_m = (i_frame.x * i_frame.x + i_frame.y * i_frame.y).sqrt();
    let rho_h = (d_frame.x * d_frame.x + d_frame.y * d_frame.y).sqrt();
    let alpha =
        (i_frame.z * rho_h - d_frame.z * rho_m).atan2(rho_m * rho_h + i_frame.z * d_frame.z);
    let beta = (d_frame.x * i_frame.y - d_frame.y * i_frame.x)
        .atan2(d_frame.x * i_frame.x + d_frame.y * i_frame.y);
    (alpha, beta)
}

/// Relative distance to the pole below which the angle Jacobian is not trusted.
const POLE_EPS: f64 = 1e-6;

impl FulcrumEkf {
    /// A filter with the given parameters.
    pub fn new(params: EkfParams) -> Result<Self, ParamError> {
        params.validate()?;
        let frame_from_world = match params.frame {
            AngleFrame::Fixed { frame_from_world } => frame_from_world,
            AngleFrame::World | AngleFrame::Recentring { .. } => Rotation3::identity(),
        };
        let recentre_below_cos = match params.frame {
            AngleFrame::Recentring { max_deviation } => max_deviation.cos(),
            _ => f64::NEG_INFINITY,
        };
        Ok(Self {
            params,
            state: None,
            frame_from_world,
            recentre_below_cos,
            recentrings: 0,
            last_nis: f64::NAN,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &EkfParams {
        &self.params
    }

    /// Estimated wrist position, once initialised.
    pub fn wrist_world(&self) -> Option<Point3<f64>> {
        self.state
            .as_ref()
            .map(|s| Point3::from(s.x.fixed_rows::<3>(0).into_owned()))
    }

    /// Covariance of the fulcrum estimate (world frame, m²), once initialised.
    pub fn fulcrum_covariance(&self) -> Option<Matrix3<f64>> {
        self.state
            .as_ref()
            .map(|s| s.p.fixed_view::<3, 3>(3, 3).into_owned())
    }

    /// The full 6×6 state covariance `[p; f]`, once initialised.
    pub fn covariance(&self) -> Option<Matrix6> {
        self.state.as_ref().map(|s| s.p)
    }

    /// Normalised innovation squared of the last update (NaN before the first).
    pub fn last_nis(&self) -> f64 {
        self.last_nis
    }

    /// How many times the recentring angle frame was re-chosen.
    pub fn recentrings(&self) -> u64 {
        self.recentrings
    }

    /// The rotation from world into the current angle frame.
    pub fn frame_from_world(&self) -> &Rotation3<f64> {
        &self.frame_from_world
    }

    /// The measurement model `h(x)` (eq. 7) in the current angle frame: `[p; α; β]`.
    pub fn measurement_model(&self, x: &Vector6) -> Vector5 {
        let d_frame = self.frame_from_world * (x.fixed_rows::<3>(3) - x.fixed_rows::<3>(0));
        let (alpha, beta) = alt_azimuth(&d_frame);
        Vector5::new(x[0], x[1], x[2], alpha, beta)
    }

    /// The analytic Jacobian `∂h/∂x` at `x`, `None` where the angles are singular.
    pub fn measurement_jacobian(&self, x: &Vector6) -> Option<Matrix5x6> {
        let d_frame = self.frame_from_world * (x.fixed_rows::<3>(3) - x.fixed_rows::<3>(0));
        let j_frame = alt_azimuth_jacobian(&d_frame, POLE_EPS)?;
        let j_world = j_frame * self.frame_from_world.matrix();
        let mut h = Matrix5x6::zeros();
        h.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
        h.fixed_view_mut::<2, 3>(3, 0).copy_from(&(-j_world));
        h.fixed_view_mut::<2, 3>(3, 3).copy_from(&j_world);
        Some(h)
    }

    fn initial_state(&self, m: &Measurement) -> State {
        let p0 = m.p_world().coords;
        let f0 = match self.params.initial_fulcrum {
            InitialFulcrum::AlongFirstAxis { depth } => p0 + m.dir_world().into_inner() * depth,
            InitialFulcrum::At(f) => f.coords,
        };
        let mut x = Vector6::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&p0);
        x.fixed_rows_mut::<3>(3).copy_from(&f0);
        let sp = self.params.initial_wrist_std.powi(2);
        let sf = self.params.initial_fulcrum_std.powi(2);
        let p = Matrix6::from_diagonal(&Vector6::new(sp, sp, sp, sf, sf, sf));
        State { x, p, t: m.t() }
    }

    /// Prediction (eq. 4) of the covariance: `prior` grown by the random-walk noise over `dt`.
    fn predicted_covariance(&self, prior: &Matrix6, dt: f64) -> Matrix6 {
        let qp = self.params.wrist_process_std.powi(2) * dt;
        let qf = self.params.fulcrum_process_std.powi(2) * dt;
        let mut p = *prior;
        for k in 0..3 {
            p[(k, k)] += qp;
            p[(k + 3, k + 3)] += qf;
        }
        p
    }

    /// The diagonal of the measurement noise R for the measured direction `i_frame` (unit, in
    /// the angle frame).
    fn measurement_noise(&self, i_frame: &Vector3<f64>) -> Vector5 {
        // Measurement noise, eq. 8: σβ = σα / cos α with cos²α~ = i_x² + i_y² for the unit
        // measured direction (floored so R stays finite at the pole).
        let sp2 = self.params.wrist_measurement_std.powi(2);
        let sa2 = self.params.angle_measurement_std.powi(2);
        let cos2 = (i_frame.x * i_frame.x + i_frame.y * i_frame.y).max(1e-12);
        Vector5::new(sp2, sp2, sp2, sa2, sa2 / cos2)
    }

    fn recentre_if_needed(&mut self, m: &Measurement) {
        if let AngleFrame::Recentring { .. } = self.params.frame {
            let x_axis = self.frame_from_world.matrix().row(0).transpose();
            if x_axis.dot(m.dir_world()) < self.recentre_below_cos {
                self.frame_from_world = frame_centred_on(m.dir_world());
                self.recentrings += 1;
            }
        }
    }
}

impl FulcrumEstimator for FulcrumEkf {
    fn update(&mut self, m: &Measurement) -> UpdateOutcome {
        let Some(prior) = self.state else {
            if matches!(self.params.frame, AngleFrame::Recentring { .. }) {
                self.frame_from_world = frame_centred_on(m.dir_world());
                self.recentrings += 1;
            }
            self.state = Some(self.initial_state(m));
            return UpdateOutcome::Updated;
        };
        let dt = m.t() - prior.t;
        if !(dt >= 0.0) {
            return UpdateOutcome::Rejected(Rejection::OutOfOrder);
        }
        let saved_frame = self.frame_from_world;
        self.recentre_if_needed(m);

        // Prediction (eq. 4): x stays, P grows by the random-walk noise.
        let p = self.predicted_covariance(&prior.p, dt);
        let x = prior.x;

        // d = f − p in the angle frame; J = ∂(α, β)/∂f = −∂(α, β)/∂p (world), so that
        // H = [[I, 0], [−J, J]]. Every product below uses that structure instead of dense H.
        let d_world = x.fixed_rows::<3>(3) - x.fixed_rows::<3>(0);
        let d_frame = self.frame_from_world * d_world;
        let Some(j_frame) = alt_azimuth_jacobian(&d_frame, POLE_EPS) else {
            self.frame_from_world = saved_frame;
            return UpdateOutcome::Rejected(Rejection::DegenerateGeometry);
        };
        let j: Matrix2x3<f64> = j_frame * self.frame_from_world.matrix();
        let i_frame = self.frame_from_world * m.dir_world().into_inner();
        let (alpha_res, beta_res) = angle_residuals(&i_frame, &d_frame);
        let pm = m.p_world();
        let innovation = Vector5::new(pm.x - x[0], pm.y - x[1], pm.z - x[2], alpha_res, beta_res);

        let r_diag = self.measurement_noise(&i_frame);
        let (hp, s) = innovation_covariance(&p, &j, &r_diag);
        let Some(l) = cholesky_lower(&s) else {
            self.frame_from_world = saved_frame;
            return UpdateOutcome::Rejected(Rejection::SingularInnovation);
        };
        // NIS = ‖L⁻¹ y‖².
        let nis = solve_lower(&l, &innovation).norm_squared();
        if let Some(gate) = self.params.nis_gate
            && !(nis <= gate)
        {
            self.frame_from_world = saved_frame;
            return UpdateOutcome::Rejected(Rejection::OutlierGate);
        }
        // K = P Hᵀ S⁻¹  ⇔  Kᵀ = S⁻¹ (H P) since P and S are symmetric.
        let k_gain = solve_lower_transposed(&l, &solve_lower(&l, &hp)).transpose();
        let x_new = x + k_gain * innovation;
        // B = (I − KH) P = P − K (HP).
        let b = p - k_gain * hp;
        let p_new = match self.params.covariance_update {
            CovarianceUpdate::Joseph => joseph_covariance(&b, &k_gain, &j, &r_diag),
            CovarianceUpdate::Standard => (b + b.transpose()) * 0.5,
        };
        if !x_new.iter().all(|v| v.is_finite()) || !p_new.iter().all(|v| v.is_finite()) {
            self.frame_from_world = saved_frame;
            return UpdateOutcome::Rejected(Rejection::SingularInnovation);
        }
        self.last_nis = nis;
        self.state = Some(State {
            x: x_new,
            p: p_new,
            t: m.t(),
        });
        UpdateOutcome::Updated
    }

    fn fulcrum_world(&self) -> Option<Point3<f64>> {
        self.state
            .as_ref()
            .map(|s| Point3::from(s.x.fixed_rows::<3>(3).into_owned()))
    }

    fn fulcrum_covariance_world(&self) -> Option<Matrix3<f64>> {
        self.fulcrum_covariance()
    }

    fn reset(&mut self) {
        self.state = None;
        self.frame_from_world = match self.params.frame {
            AngleFrame::Fixed { frame_from_world } => frame_from_world,
            _ => Rotation3::identity(),
        };
        self.recentrings = 0;
        self.last_nis = f64::NAN;
    }
}

/// `HP` and the innovation covariance `S = HP Hᵀ + R` for `H = [[I, 0], [−J, J]]` (`j` is J,
/// `r_diag` R's diagonal), using H's structure instead of a dense product.
fn innovation_covariance(
    p: &Matrix6,
    j: &Matrix2x3<f64>,
    r_diag: &Vector5,
) -> (Matrix5x6, Matrix5) {
    // HP: the wrist rows of P, then J (P_f − P_p).
    let mut hp = Matrix5x6::zeros();
    let p_rows = p.fixed_view::<3, 6>(0, 0);
    hp.fixed_view_mut::<3, 6>(0, 0).copy_from(&p_rows);
    hp.fixed_view_mut::<2, 6>(3, 0)
        .copy_from(&(j * (p.fixed_view::<3, 6>(3, 0) - p_rows)));
    // S = HP Hᵀ + R: columns 0..3 are HP's, columns 3..5 are (HP_f − HP_p) Jᵀ.
    let mut s = Matrix5::zeros();
    s.fixed_view_mut::<5, 3>(0, 0)
        .copy_from(&hp.fixed_view::<5, 3>(0, 0));
    s.fixed_view_mut::<5, 2>(0, 3)
        .copy_from(&((hp.fixed_view::<5, 3>(0, 3) - hp.fixed_view::<5, 3>(0, 0)) * j.transpose()));
    for k in 0..5 {
        s[(k, k)] += r_diag[k];
    }
    (hp, s)
}

/// The Joseph form of the covariance update from `b` = (I − KH) P, the gain `k_gain`, J (`j`)
/// and R's diagonal (`r_diag`).
fn joseph_covariance(
    b: &Matrix6,
    k_gain: &Matrix6x5,
    j: &Matrix2x3<f64>,
    r_diag: &Vector5,
) -> Matrix6 {
    // (I − KH) P (I − KH)ᵀ + K R Kᵀ = B − (B Hᵀ) Kᵀ + K R Kᵀ = B + (K R − B Hᵀ) Kᵀ,
    // the Joseph form for any K, evaluated in this order to use H's structure.
    let mut kr_minus_bh = *k_gain;
    for c in 0..5 {
        kr_minus_bh.column_mut(c).scale_mut(r_diag[c]);
    }
    let b_p = b.fixed_view::<6, 3>(0, 0);
    let bh_angles = (b.fixed_view::<6, 3>(0, 3) - b_p) * j.transpose();
    let mut bh = SMatrix::<f64, 6, 5>::zeros();
    bh.fixed_view_mut::<6, 3>(0, 0).copy_from(&b_p);
    bh.fixed_view_mut::<6, 2>(0, 3).copy_from(&bh_angles);
    kr_minus_bh -= bh;
    // The result is symmetric in exact arithmetic: evaluate the upper triangle
    // only (21 of 36 entries) and mirror it, which also symmetrises.
    let mut out = Matrix6::zeros();
    for c in 0..6 {
        for r in 0..=c {
            let mut v = b[(r, c)];
            for k in 0..5 {
                v += kr_minus_bh[(r, k)] * k_gain[(c, k)];
            }
            out[(r, c)] = v;
            out[(c, r)] = v;
        }
    }
    out
}

impl FulcrumEkf {
    /// Direction `(f − p)/‖f − p‖` predicted by the state, world frame.
    pub fn predicted_direction_world(&self) -> Option<Vector3<f64>> {
        let s = self.state.as_ref()?;
        let d = s.x.fixed_rows::<3>(3) - s.x.fixed_rows::<3>(0);
        let n = d.norm();
        (n > 0.0).then(|| d / n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angles::wrap_angle;
    use nalgebra::Vector3;
    use std::f64::consts::PI;

    fn circle(t: f64) -> Point3<f64> {
        let phase = PI * t;
        Point3::new(0.075 * phase.cos(), 0.075 * phase.sin(), 0.25)
    }

    #[test]
    fn jacobian_matches_finite_differences_of_h() {
        for frame in [
            AngleFrame::World,
            AngleFrame::Fixed {
                frame_from_world: Rotation3::from_euler_angles(0.3, -1.1, 0.7),
            },
        ] {
            let ekf = FulcrumEkf::new(EkfParams {
                frame,
                ..EkfParams::default()
            })
            .expect("valid");
            let x = Vector6::new(0.05, -0.02, 0.25, 0.01, 0.02, -0.01);
            let h = ekf.measurement_jacobian(&x).expect("regular");
            let eps = 1e-7;
            for k in 0..6 {
                let mut xp = x;
                let mut xm = x;
                xp[k] += eps;
                xm[k] -= eps;
                let hp = ekf.measurement_model(&xp);
                let hm = ekf.measurement_model(&xm);
                for r in 0..5 {
                    let mut diff = hp[r] - hm[r];
                    if r >= 3 {
                        diff = wrap_angle(diff);
                    }
                    let fd = diff / (2.0 * eps);
                    // Central differences: truncation O(eps²·h''') ≈ 1e-12, rounding
                    // O(1e-16/eps) ≈ 1e-9; 1e-6 leaves a wide margin and still catches any
                    // wrong sign or factor.
                    assert!(
                        (h[(r, k)] - fd).abs() < 1e-6,
                        "{frame:?} H[{r},{k}] = {} vs fd {fd}",
                        h[(r, k)]
                    );
                }
            }
        }
    }

    #[test]
    fn noiseless_circle_converges_and_covariance_stays_symmetric_pd() {
        let f = Point3::new(0.0, 0.0, 0.0);
        let mut ekf = FulcrumEkf::new(EkfParams::default()).expect("valid");
        for k in 0..4000 {
            let t = k as f64 * 1e-3;
            let p = circle(t);
            let out = ekf.update(&Measurement::new(t, p, f - p).expect("valid"));
            assert_eq!(out, UpdateOutcome::Updated);
            let cov = ekf.covariance().expect("initialised");
            assert_eq!(cov, cov.transpose());
            assert!(cov.cholesky().is_some(), "P lost definiteness at step {k}");
        }
        let err = (ekf.fulcrum_world().expect("initialised") - f).norm();
        // Noise-free data with σα = 0.2° assumed: after two revolutions the remaining error is a
        // few µm (the prior's pull); 0.1 mm is the slack for the default tuning.
        assert!(err < 1e-4, "error {err}");
    }

    /// The structured update against the textbook one written with dense H, on a state with
    /// correlated covariance and a non-trivial angle frame.
    #[test]
    fn structured_update_equals_the_dense_joseph_form() {
        let frame = AngleFrame::Fixed {
            frame_from_world: Rotation3::from_euler_angles(0.2, 0.4, -0.3),
        };
        for update in [CovarianceUpdate::Joseph, CovarianceUpdate::Standard] {
            let params = EkfParams {
                frame,
                covariance_update: update,
                ..EkfParams::default()
            };
            let mut ekf = FulcrumEkf::new(params).expect("valid");
            let f = Point3::new(0.01, -0.02, 0.0);
            for k in 0..50 {
                let t = k as f64 * 1e-3;
                let p = circle(t * 10.0);
                ekf.update(&Measurement::new(t, p, f - p).expect("valid"));
            }
            let before = ekf.state.expect("initialised");
            let t = 0.051;
            let p_meas = circle(0.6) + Vector3::new(1e-5, -2e-5, 0.0);
            let dir = Vector3::new(0.002, 0.001, 0.0) + (f - p_meas);
            let m = Measurement::new(t, p_meas, dir).expect("valid");
            ekf.update(&m);
            let after = ekf.state.expect("initialised");

            // Dense reference.
            let mut p = before.p;
            let dt = t - before.t;
            for k in 0..3 {
                p[(k, k)] += params.wrist_process_std.powi(2) * dt;
                p[(k + 3, k + 3)] += params.fulcrum_process_std.powi(2) * dt;
            }
            let h = ekf.measurement_jacobian(&before.x).expect("regular");
            let z_h = ekf.measurement_model(&before.x);
            let (am, bm) = alt_azimuth(&(ekf.frame_from_world() * m.dir_world().into_inner()));
            let y = Vector5::new(
                p_meas.x - z_h[0],
                p_meas.y - z_h[1],
                p_meas.z - z_h[2],
                wrap_angle(am - z_h[3]),
                wrap_angle(bm - z_h[4]),
            );
            let sp2 = params.wrist_measurement_std.powi(2);
            let sa2 = params.angle_measurement_std.powi(2);
            let r =
                Matrix5::from_diagonal(&Vector5::new(sp2, sp2, sp2, sa2, sa2 / am.cos().powi(2)));
            let s = h * p * h.transpose() + r;
            let k = p * h.transpose() * s.try_inverse().expect("invertible");
            let x_ref = before.x + k * y;
            let ikh = Matrix6::identity() - k * h;
            let p_ref = match update {
                CovarianceUpdate::Joseph => ikh * p * ikh.transpose() + k * r * k.transpose(),
                CovarianceUpdate::Standard => ikh * p,
            };
            // Same algebra, different rounding order; P's entries are ≥ 1e-12, so 1e-9
            // relative to its largest entry is rounding, while any structural slip is O(1).
            assert!((after.x - x_ref).norm() < 1e-12, "{update:?}: x");
            let scale = p_ref.amax();
            assert!((after.p - p_ref).amax() < 1e-9 * scale, "{update:?}: P");
        }
    }

    #[test]
    fn direct_residuals_equal_wrapped_differences() {
        let dirs = [
            Vector3::new(-1.0, 1e-3, 0.2),
            Vector3::new(-1.0, -1e-3, -0.3),
            Vector3::new(0.3, 0.4, -0.8),
            Vector3::new(0.0, -0.9, 0.1),
            Vector3::new(0.7, 0.1, 0.7),
        ];
        for i in &dirs {
            for d in &dirs {
                let i = i.normalize();
                let (ra, rb) = angle_residuals(&i, &(d * 0.3));
                let (am, bm) = alt_azimuth(&i);
                let (ah, bh) = alt_azimuth(d);
                assert!((ra - wrap_angle(am - ah)).abs() < 1e-12, "α: {i:?} {d:?}");
                let diff = wrap_angle(rb - wrap_angle(bm - bh));
                assert!(diff.abs() < 1e-12, "β: {i:?} {d:?}");
            }
        }
    }

    /// An instrument pointing along world −x sits on the ±π cut of β in the world frame: noisy
    /// measurements land on both sides of it. Without the wrap, every second innovation would be
    /// ≈ 2π and the filter would be thrown across the workspace.
    #[test]
    fn beta_cut_at_pi_does_not_disturb_the_filter() {
        let f = Point3::new(0.0, 0.0, 0.0);
        let mut ekf = FulcrumEkf::new(EkfParams {
            frame: AngleFrame::World,
            ..EkfParams::default()
        })
        .expect("valid");
        for k in 0..4000 {
            let t = k as f64 * 1e-3;
            let phase = PI * t;
            // The wrist circles in the y–z plane on the +x side: d points along −x.
            let p = Point3::new(0.25, 0.075 * phase.cos(), 0.075 * phase.sin());
            let d = f - p;
            // Alternate a tiny azimuth error to either side of the cut.
            let wobble = if k % 2 == 0 { 1e-4 } else { -1e-4 };
            let meas = Vector3::new(d.x, d.y + wobble * d.norm(), d.z);
            let (_, beta) = alt_azimuth(&meas);
            if k > 0 {
                assert!(beta.abs() > 2.0, "β {beta} should sit near ±π");
            }
            assert!(
                !ekf.update(&Measurement::new(t, p, meas).expect("valid"))
                    .is_rejected()
            );
        }
        let err = (ekf.fulcrum_world().expect("initialised") - f).norm();
        // ±1e-4 rad alternating errors average out; 1 mm bounds what 0.1 mrad of bias could do
        // at 25 cm, while an unwrapped 2π innovation would leave metres of error.
        assert!(err < 1e-3, "error {err}");
    }

    #[test]
    fn rejects_out_of_order_and_keeps_state() {
        let f = Point3::origin();
        let mut ekf = FulcrumEkf::new(EkfParams::default()).expect("valid");
        let p = circle(0.0);
        ekf.update(&Measurement::new(1.0, p, f - p).expect("valid"));
        let before = ekf.clone().fulcrum_world();
        let out = ekf.update(&Measurement::new(0.5, p, f - p).expect("valid"));
        assert_eq!(out, UpdateOutcome::Rejected(Rejection::OutOfOrder));
        assert_eq!(ekf.fulcrum_world(), before);
    }

    #[test]
    fn invalid_params_are_named() {
        let err = FulcrumEkf::new(EkfParams {
            angle_measurement_std: -1.0,
            ..EkfParams::default()
        })
        .expect_err("negative noise");
        assert!(err.to_string().contains("angle_measurement_std"), "{err}");
    }
}
