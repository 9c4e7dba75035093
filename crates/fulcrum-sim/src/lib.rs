//! # fulcrum-sim
//!
//! The simulation side of fulcrum: the estimator configuration shared by every front end
//! ([`estimators`]), prescribed incision and wrist motions ([`motion`]) and the orientation
//! sensor models of the paper's kinematic experiments ([`sensors`]).
//!
//! Randomness lives here, never in `fulcrum-estimation`: every noise source takes an explicit
//! RNG, so a scene and a seed give the same numbers bit for bit.

pub mod agent;
pub mod arm;
pub mod body_wall;
pub mod controller;
pub mod error;
pub mod estimators;
pub mod expect;
pub mod haptics;
pub mod motion;
pub mod overrides;
pub mod palette;
pub mod physics;
pub mod robot;
pub mod run;
pub mod scene;
pub mod sensors;
pub mod world;

pub use estimators::{EstimatorConfigError, EstimatorsConfig};

/// An error and its sources on one line, `outer: inner: innermost`, as the CLI prints them.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}
pub use motion::{IncisionMotion, MotionError, WristCircle};
pub use sensors::DirectionSensor;
