//! The Extended Kalman Filter of eqs. 1–8.

use crate::angles::{AngleFrame, alt_azimuth, alt_azimuth_jacobian, frame_centred_on, wrap_angle};
use crate::error::{ParamError, non_negative, positive};
use crate::{FulcrumEstimator, Measurement, Rejection, UpdateOutcome};
use nalgebra::{Matrix3, Point3, Rotation3, SMatrix, SVector, Vector3};

type Vector5 = SVector<f64, 5>;
type Vector6 = SVector<f64, 6>;
type Matrix6 = SMatrix<f64, 6, 6>;
type Matrix5x6 = SMatrix<f64, 5, 6>;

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

impl Default for EkfParams {
    fn default() -> Self {
        Self {
            wrist_process_std: 0.05,
            fulcrum_process_std: 1e-4,
            wrist_measurement_std: 1e-5,
            angle_measurement_std: 0.2f64.to_radians(),
            initial_fulcrum: InitialFulcrum::AlongFirstAxis { depth: 0.15 },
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
    recentrings: u64,
    last_nis: f64,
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
        Ok(Self {
            params,
            state: None,
            frame_from_world,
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

    fn recentre_if_needed(&mut self, m: &Measurement) {
        if let AngleFrame::Recentring { max_deviation } = self.params.frame {
            let x_axis = self.frame_from_world.matrix().row(0).transpose();
            if x_axis.dot(m.dir_world()) < max_deviation.cos() {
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
        let qp = self.params.wrist_process_std.powi(2) * dt;
        let qf = self.params.fulcrum_process_std.powi(2) * dt;
        let mut p = prior.p;
        for k in 0..3 {
            p[(k, k)] += qp;
            p[(k + 3, k + 3)] += qf;
        }
        let x = prior.x;

        let Some(h) = self.measurement_jacobian(&x) else {
            self.frame_from_world = saved_frame;
            return UpdateOutcome::Rejected(Rejection::DegenerateGeometry);
        };
        let predicted = self.measurement_model(&x);
        let i_frame = self.frame_from_world * m.dir_world().into_inner();
        let (alpha_m, beta_m) = alt_azimuth(&i_frame);
        let pm = m.p_world();
        let innovation = Vector5::new(
            pm.x - predicted[0],
            pm.y - predicted[1],
            pm.z - predicted[2],
            wrap_angle(alpha_m - predicted[3]),
            wrap_angle(beta_m - predicted[4]),
        );

        // Measurement noise, eq. 8: σβ = σα / cos α (cos α floored so R stays finite at the pole).
        let sp2 = self.params.wrist_measurement_std.powi(2);
        let sa2 = self.params.angle_measurement_std.powi(2);
        let cos2 = alpha_m.cos().powi(2).max(1e-12);
        let r_diag = Vector5::new(sp2, sp2, sp2, sa2, sa2 / cos2);

        let hp = h * p;
        let mut s = hp * h.transpose();
        for k in 0..5 {
            s[(k, k)] += r_diag[k];
        }
        let Some(chol) = s.cholesky() else {
            self.frame_from_world = saved_frame;
            return UpdateOutcome::Rejected(Rejection::SingularInnovation);
        };
        let nis = innovation.dot(&chol.solve(&innovation));
        if let Some(gate) = self.params.nis_gate
            && !(nis <= gate)
        {
            self.frame_from_world = saved_frame;
            return UpdateOutcome::Rejected(Rejection::OutlierGate);
        }
        // K = P Hᵀ S⁻¹  ⇔  Kᵀ = S⁻¹ (H P) since P and S are symmetric.
        let k_gain = chol.solve(&hp).transpose();
        let x_new = x + k_gain * innovation;
        let mut i_kh = -k_gain * h;
        for k in 0..6 {
            i_kh[(k, k)] += 1.0;
        }
        let mut p_new = match self.params.covariance_update {
            CovarianceUpdate::Joseph => {
                let mut kr = k_gain;
                for c in 0..5 {
                    kr.column_mut(c).scale_mut(r_diag[c]);
                }
                i_kh * p * i_kh.transpose() + kr * k_gain.transpose()
            }
            CovarianceUpdate::Standard => i_kh * p,
        };
        p_new = (p_new + p_new.transpose()) * 0.5;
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

    fn reset(&mut self) {
        *self = Self {
            params: self.params,
            state: None,
            frame_from_world: match self.params.frame {
                AngleFrame::Fixed { frame_from_world } => frame_from_world,
                _ => Rotation3::identity(),
            },
            recentrings: 0,
            last_nis: f64::NAN,
        };
    }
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
