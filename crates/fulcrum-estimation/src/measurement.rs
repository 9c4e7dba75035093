//! What the robot measures at one instant, and its validation.

use nalgebra::{Point3, Unit, Vector3};

/// A raw sample as it comes from a robot log or a simulated sensor: any field may be NaN
/// (missing) or garbage. Turn it into a [`Measurement`] with [`Measurement::try_from_sample`]
/// before it reaches an estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time of the sample, s.
    pub t: f64,
    /// Measured wrist position `p~` in the world frame, m.
    pub p_world: Vector3<f64>,
    /// Measured instrument direction `i~` in the world frame, from the wrist towards the tip
    /// (any non-zero length; it is normalised on validation).
    pub dir_world: Vector3<f64>,
}

impl Sample {
    /// A sample with every field missing (NaN) at time `t`.
    pub fn missing(t: f64) -> Self {
        Self {
            t,
            p_world: Vector3::repeat(f64::NAN),
            dir_world: Vector3::repeat(f64::NAN),
        }
    }
}

/// Why a [`Sample`] could not become a [`Measurement`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InvalidSample {
    /// The time stamp is NaN or infinite.
    #[error("sample time {t} is not finite")]
    NonFiniteTime {
        /// The offending time stamp.
        t: f64,
    },
    /// A wrist position component is NaN or infinite.
    #[error("wrist position at t = {t} s is not finite")]
    NonFinitePosition {
        /// Time of the sample.
        t: f64,
    },
    /// A direction component is NaN or infinite.
    #[error("instrument direction at t = {t} s is not finite")]
    NonFiniteDirection {
        /// Time of the sample.
        t: f64,
    },
    /// The direction vector has (almost) zero length.
    #[error("instrument direction at t = {t} s has zero length ({norm})")]
    ZeroDirection {
        /// Time of the sample.
        t: f64,
        /// Length of the direction vector.
        norm: f64,
    },
    /// The time stamp is finite but beyond [`Measurement::MAX_ABS_TIME`].
    #[error("sample time {t} is outside ±1e12 s")]
    TimeOutOfRange {
        /// The offending time stamp.
        t: f64,
    },
    /// The time stamp is earlier than the last accepted sample's (a stream must not go back in
    /// time; equal time stamps are accepted).
    #[error("sample time {t} s is earlier than the previous sample's {previous} s")]
    TimeBackwards {
        /// The offending time stamp.
        t: f64,
        /// The last accepted time stamp.
        previous: f64,
    },
    /// A wrist position component is finite but beyond [`Measurement::MAX_ABS_POSITION`].
    #[error("wrist position at t = {t} s is outside ±1000 m (largest component {largest})")]
    PositionOutOfRange {
        /// Time of the sample.
        t: f64,
        /// The largest absolute component, m.
        largest: f64,
    },
}

impl InvalidSample {
    /// A short name of the reason, for counts (`non-finite time`, `zero direction`, …).
    pub fn reason(&self) -> &'static str {
        match self {
            Self::NonFiniteTime { .. } => "time missing or not finite",
            Self::NonFinitePosition { .. } => "wrist position missing or not finite",
            Self::NonFiniteDirection { .. } => "direction missing or not finite",
            Self::ZeroDirection { .. } => "zero-length direction",
            Self::TimeOutOfRange { .. } => "time beyond ±1e12 s",
            Self::TimeBackwards { .. } => "time earlier than the previous sample's",
            Self::PositionOutOfRange { .. } => "wrist position beyond ±1000 m",
        }
    }
}

/// A validated measurement: finite time, finite wrist position, unit instrument direction.
/// Estimators only ever see these, so NaN can never enter a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    t: f64,
    p_world: Point3<f64>,
    dir_world: Unit<Vector3<f64>>,
}

impl Measurement {
    /// Smallest direction length accepted before normalisation.
    pub const MIN_DIRECTION_NORM: f64 = 1e-9;
    /// Largest accepted |time stamp|, s: far beyond any log (Unix time is about 1.8e9 s), and
    /// small enough that time differences and the EKF's process noise stay finite.
    pub const MAX_ABS_TIME: f64 = 1e12;
    /// Largest accepted |wrist position component|, m: a surgical robot works within a few
    /// metres; beyond a kilometre the value is a unit or logging error, and squares of such
    /// values are where the estimators' arithmetic would lose its precision or overflow.
    pub const MAX_ABS_POSITION: f64 = 1e3;

    /// Validates and normalises a measurement.
    pub fn new(
        t: f64,
        p_world: Point3<f64>,
        dir_world: Vector3<f64>,
    ) -> Result<Self, InvalidSample> {
        if !t.is_finite() {
            return Err(InvalidSample::NonFiniteTime { t });
        }
        if !p_world.coords.iter().all(|v| v.is_finite()) {
            return Err(InvalidSample::NonFinitePosition { t });
        }
        if !dir_world.iter().all(|v| v.is_finite()) {
            return Err(InvalidSample::NonFiniteDirection { t });
        }
        if t.abs() > Self::MAX_ABS_TIME {
            return Err(InvalidSample::TimeOutOfRange { t });
        }
        let largest = p_world.coords.amax();
        if largest > Self::MAX_ABS_POSITION {
            return Err(InvalidSample::PositionOutOfRange { t, largest });
        }
        let norm = dir_world.norm();
        if norm.is_finite() && norm >= Self::MIN_DIRECTION_NORM {
            return Ok(Self {
                t,
                p_world,
                dir_world: Unit::new_unchecked(dir_world / norm),
            });
        }
        // The direction's length overflowed (components near f64::MAX): scale by the largest
        // component first. Any direction is a direction, whatever its length's units.
        let scale = dir_world.amax();
        if norm.is_infinite() && scale.is_finite() {
            let d = dir_world / scale;
            return Ok(Self {
                t,
                p_world,
                dir_world: Unit::new_normalize(d),
            });
        }
        Err(InvalidSample::ZeroDirection { t, norm })
    }

    /// Validates a raw [`Sample`].
    pub fn try_from_sample(sample: &Sample) -> Result<Self, InvalidSample> {
        Self::new(sample.t, Point3::from(sample.p_world), sample.dir_world)
    }

    /// Time, s.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Measured wrist position in the world frame, m.
    pub fn p_world(&self) -> &Point3<f64> {
        &self.p_world
    }

    /// Measured unit instrument direction in the world frame (wrist towards tip).
    pub fn dir_world(&self) -> &Unit<Vector3<f64>> {
        &self.dir_world
    }
}

impl TryFrom<&Sample> for Measurement {
    type Error = InvalidSample;
    fn try_from(sample: &Sample) -> Result<Self, Self::Error> {
        Self::try_from_sample(sample)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalises_direction() {
        let m =
            Measurement::new(0.0, Point3::origin(), Vector3::new(0.0, 0.0, -2.0)).expect("valid");
        assert!((m.dir_world().into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
    }

    #[test]
    fn rejects_every_kind_of_garbage() {
        let ok_p = Point3::new(0.1, 0.2, 0.3);
        let ok_d = Vector3::new(0.0, 0.0, -1.0);
        assert!(matches!(
            Measurement::new(f64::NAN, ok_p, ok_d),
            Err(InvalidSample::NonFiniteTime { .. })
        ));
        assert!(matches!(
            Measurement::new(0.0, Point3::new(f64::INFINITY, 0.0, 0.0), ok_d),
            Err(InvalidSample::NonFinitePosition { .. })
        ));
        assert!(matches!(
            Measurement::new(0.0, ok_p, Vector3::new(0.0, f64::NAN, 1.0)),
            Err(InvalidSample::NonFiniteDirection { .. })
        ));
        assert!(matches!(
            Measurement::new(0.0, ok_p, Vector3::zeros()),
            Err(InvalidSample::ZeroDirection { .. })
        ));
        assert!(Measurement::try_from_sample(&Sample::missing(1.0)).is_err());
    }

    #[test]
    fn finite_but_absurd_values_are_refused_or_handled_without_overflow() {
        let ok_p = Point3::new(0.1, 0.2, 0.3);
        let ok_d = Vector3::new(0.0, 0.0, -1.0);
        assert!(matches!(
            Measurement::new(1e300, ok_p, ok_d),
            Err(InvalidSample::TimeOutOfRange { .. })
        ));
        assert!(matches!(
            Measurement::new(0.0, Point3::new(0.0, -1e300, 0.0), ok_d),
            Err(InvalidSample::PositionOutOfRange { largest, .. }) if largest == 1e300
        ));
        // A Unix time stamp is fine.
        assert!(Measurement::new(1.8e9, ok_p, ok_d).is_ok());
        // Components whose squares overflow still give the direction.
        let m = Measurement::new(0.0, ok_p, Vector3::new(f64::MAX, 0.0, -f64::MAX)).expect("ok");
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((m.dir_world().into_inner() - Vector3::new(h, 0.0, -h)).norm() < 1e-15);
        // Subnormal components are a zero direction, not a NaN.
        assert!(matches!(
            Measurement::new(0.0, ok_p, Vector3::new(1e-320, 0.0, 0.0)),
            Err(InvalidSample::ZeroDirection { .. })
        ));
    }
}
