//! # fulcrum-sim
//!
//! The simulation side of fulcrum: the scene file ([`scene`], composed of each stage's own
//! section, its numbers of range types checked as they are read ([`range`]), with the errors and
//! field checks of [`error`]), the world and its step ([`world`]:
//! incision, hand, controller and virtual wall, body wall, physics, sensors, estimators), the
//! robot from its URDF ([`robot`], [`arm`]) on rapier ([`physics`]), the body-wall models and their
//! registry ([`body_wall`]), the hands ([`agent`]), the haptic wall ([`haptics`]), the geometry of
//! virtual fixtures of any shape ([`fixtures`]), the sensors ([`sensors`]), the estimator
//! configuration shared by every front end ([`estimators`]), prescribed incision and wrist motions
//! ([`motion`]), the `[[expect]]` tables ([`expect`]), values set by path ([`overrides`]), the one
//! loop that runs a world ([`run`]) and the step's per-stage timers ([`stages`]).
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
pub mod fixtures;
pub mod haptics;
pub mod histogram;
pub mod input;
pub mod motion;
pub mod overrides;
pub mod pacer;
pub mod palette;
pub mod physics;
pub mod range;
pub mod robot;
pub mod run;
pub mod scene;
pub mod sensors;
pub mod stability;
pub mod stages;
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
