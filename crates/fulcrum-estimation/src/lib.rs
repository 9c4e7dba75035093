//! # fulcrum-estimation
//!
//! Estimators of the fulcrum (the incision point an instrument pivots about in minimally invasive
//! surgery) and of the instrument tip, from what a passive-wrist robot measures: its wrist position
//! `p~` and the instrument direction `i~`. After Gruijthuijsen, Dong, Morel and Vander Poorten,
//! *Leveraging the Fulcrum Point in Robotic Minimally Invasive Surgery*, IEEE RA-L 2018.
//!
//! - [`FulcrumEkf`]: the paper's Extended Kalman Filter (eqs. 1–8), state `[p; f]`.
//! - [`DongLeastSquares`]: the least-squares intersection of the last n axes (Dong & Morel 2016).
//! - [`OrtmaierPairwise`]: closest points of consecutive axis pairs, averaged (Ortmaier 2000).
//! - [`Refined`] / [`FulcrumRefinement`]: pull any estimate onto the measured axis (eqs. 9–11).
//! - [`tip_through_fulcrum`] (eq. 12), [`FilteredDirection`] (10 Hz Butterworth) and
//!   [`EstimatorBank`], which runs several of them side by side with the six tips of Sec. V-D.
//!
//! This crate is meant to be embedded in a 1 kHz robot controller: it depends on nalgebra and
//! thiserror only, does no I/O, draws no random numbers, and allocates only at construction. (The
//! optional `csv-log` feature adds `MeasurementLog`, a reader of measurement CSVs, and the csv
//! crate.)
//! Every input goes through [`Measurement`], so NaN or infinite samples are refused before they
//! reach a state.
//!
//! ```
//! use fulcrum_estimation::*;
//! use nalgebra::Point3;
//!
//! let mut ekf = Refined::new(FulcrumEkf::new(EkfParams::default())?, 0.01)?;
//! let fulcrum = Point3::new(0.0, 0.0, 0.0);
//! for k in 0..2000 {
//!     let t = k as f64 * 1e-3;
//!     let phase = std::f64::consts::PI * t;
//!     let wrist = Point3::new(0.075 * phase.cos(), 0.075 * phase.sin(), 0.25);
//!     ekf.update(&Measurement::new(t, wrist, fulcrum - wrist)?);
//! }
//! let estimate = ekf.fulcrum_world().expect("initialised");
//! assert!((estimate - fulcrum).norm() < 1e-3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Conventions
//! SI units throughout (m, s, rad). Names carry their frame: `p_world`, `dir_world`,
//! `frame_from_world`. The instrument direction points from the wrist towards the tip.
//!
//! ## Known limitations
//! - The EKF's process model is a random walk (eq. 4): a fulcrum moving periodically (breathing)
//!   is tracked with lag set by `fulcrum_process_std`, not predicted.
//! - Dong's and Ortmaier's estimators store axes only when the instrument moves (the motion gate),
//!   so they cannot follow a fulcrum that moves while the instrument is still (Fig. 3c/d).

mod angles;
mod axis;
mod bank;
mod dong;
mod ekf;
mod error;
mod estimator;
mod filter;
mod linalg;
#[cfg(feature = "csv-log")]
mod log;
mod measurement;
mod ortmaier;
mod refine;
mod tip;

pub use angles::{
    AngleFrame, DEFAULT_MAX_DEVIATION_DEG, alt_azimuth, alt_azimuth_jacobian,
    direction_from_alt_azimuth, frame_centred_on, wrap_angle,
};
pub use axis::{Axis, MotionGate};
pub use bank::{
    BankError, BankStats, EstimatorBank, FILTERED_TIP, FulcrumOutput, RAW_TIP, REFINED_SUFFIX,
    TipSelector,
};
pub use dong::{DongLeastSquares, DongParams};
pub use ekf::{
    CovarianceUpdate, DEFAULT_ANGLE_STD_DEG, DEFAULT_INITIAL_FULCRUM_DEPTH, EkfParams, FulcrumEkf,
    InitialFulcrum, angle_residuals,
};
pub use error::ParamError;
pub use estimator::{FulcrumEstimator, Rejection, UpdateOutcome};
pub use filter::{Butterworth2, FilteredDirection};
#[cfg(feature = "csv-log")]
pub use log::{LogError, LogRow, MEASUREMENT_COLUMNS, MeasurementLog};
pub use measurement::{InvalidSample, Measurement, Sample};
pub use ortmaier::{OrtmaierPairwise, OrtmaierParams};
pub use refine::{FulcrumRefinement, Refined};
pub use tip::{tip_along, tip_through_fulcrum};
