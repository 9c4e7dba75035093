//! Prescribed motions: where the incision is (fixed, step, ramp, breathing, drift, waypoints) and the
//! paper's wrist circle with holds.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// How the incision (the true fulcrum) moves, world frame, SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum IncisionMotion {
    /// Never moves.
    Fixed {
        /// Position, m.
        at: [f64; 3],
    },
    /// Jumps by `displacement` at `t_start`.
    Step {
        /// Position before the step, m.
        at: [f64; 3],
        /// Displacement, m.
        displacement: [f64; 3],
        /// Time of the step, s.
        t_start: f64,
    },
    /// Moves by `displacement` at constant speed between `t_start` and `t_end` (the paper's 5 cm
    /// sideways displacement).
    Ramp {
        /// Position before the ramp, m.
        at: [f64; 3],
        /// Total displacement, m.
        displacement: [f64; 3],
        /// Start of the ramp, s.
        t_start: f64,
        /// End of the ramp, s (> `t_start`).
        t_end: f64,
    },
    /// Sinusoidal breathing: `at + amplitude·sin(2πt/period)·direction`.
    Breathing {
        /// Mean position, m.
        at: [f64; 3],
        /// Amplitude, m.
        amplitude: f64,
        /// Period, s.
        period: f64,
        /// Direction of motion (normalised on use).
        direction: [f64; 3],
    },
    /// Breathing about a mean that moves by `displacement` at constant speed between
    /// `t_start` and `t_end` (a patient shifted, a port dragged): `Ramp` plus `Breathing`.
    Drift {
        /// Mean position before the drift, m.
        at: [f64; 3],
        /// Displacement of the mean, m.
        displacement: [f64; 3],
        /// Start of the drift, s.
        t_start: f64,
        /// End of the drift, s (> `t_start`).
        t_end: f64,
        /// Breathing amplitude, m (0: none).
        amplitude: f64,
        /// Breathing period, s.
        period: f64,
        /// Direction of the breathing (normalised on use).
        direction: [f64; 3],
    },
    /// Piecewise-linear through `(t, position)` waypoints, held before the first and after the last.
    Waypoints {
        /// Times, s, strictly increasing.
        times: Vec<f64>,
        /// Positions, m, one per time.
        positions: Vec<[f64; 3]>,
    },
}

/// Why a motion description is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MotionError {
    /// A parameter is out of range.
    #[error("{field} = {value} is invalid: it must be {requirement}")]
    Invalid {
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
}

fn smooth_fraction(t: f64, t0: f64, t1: f64) -> f64 {
    ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
}

/// A ramp's displacement at `t` (`Ramp`, `Drift`).
fn ramp_at(displacement: &[f64; 3], t_start: f64, t_end: f64, t: f64) -> Vector3<f64> {
    Vector3::from(*displacement) * smooth_fraction(t, t_start, t_end)
}

/// Breathing's displacement at `t` (`Breathing`, `Drift`).
fn breathing_at(amplitude: f64, period: f64, direction: &[f64; 3], t: f64) -> Vector3<f64> {
    Vector3::from(*direction).normalize() * (amplitude * (TAU * t / period).sin())
}

impl IncisionMotion {
    /// A fixed incision.
    pub fn fixed(at: Point3<f64>) -> Self {
        Self::Fixed { at: at.into() }
    }

    /// The same motion moved by `by`, m (every position of it).
    pub fn shifted(&self, by: &Vector3<f64>) -> Self {
        let add = |p: &[f64; 3]| -> [f64; 3] { (Point3::from(*p) + by).into() };
        let mut m = self.clone();
        match &mut m {
            Self::Fixed { at }
            | Self::Step { at, .. }
            | Self::Ramp { at, .. }
            | Self::Breathing { at, .. }
            | Self::Drift { at, .. } => *at = add(at),
            Self::Waypoints { positions, .. } => positions.iter_mut().for_each(|p| *p = add(p)),
        }
        m
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), MotionError> {
        let bad = |field, value, requirement| {
            Err(MotionError::Invalid {
                field,
                value,
                requirement,
            })
        };
        match self {
            Self::Ramp { t_start, t_end, .. } | Self::Drift { t_start, t_end, .. }
                if !(t_end > t_start) =>
            {
                bad("t_end", *t_end, "greater than t_start")
            }
            Self::Breathing { period, .. } | Self::Drift { period, .. } if !(*period > 0.0) => {
                bad("period", *period, "> 0")
            }
            Self::Breathing { direction, .. } | Self::Drift { direction, .. }
                if Vector3::from(*direction).norm() == 0.0 =>
            {
                bad("direction", 0.0, "a non-zero vector")
            }
            Self::Waypoints { times, positions } => {
                if times.is_empty() || times.len() != positions.len() {
                    return bad(
                        "positions",
                        positions.len() as f64,
                        "as many as times, and at least one",
                    );
                }
                if let Some(w) = times.windows(2).find(|w| !(w[1] > w[0])) {
                    return bad("times", w[1], "strictly increasing");
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// Position of the incision at time `t`, world frame, m.
    pub fn position_world(&self, t: f64) -> Point3<f64> {
        match self {
            Self::Fixed { at } => Point3::from(*at),
            Self::Step {
                at,
                displacement,
                t_start,
            } => {
                let d = if t >= *t_start { 1.0 } else { 0.0 };
                Point3::from(*at) + Vector3::from(*displacement) * d
            }
            Self::Ramp {
                at,
                displacement,
                t_start,
                t_end,
            } => Point3::from(*at) + ramp_at(displacement, *t_start, *t_end, t),
            Self::Breathing {
                at,
                amplitude,
                period,
                direction,
            } => Point3::from(*at) + breathing_at(*amplitude, *period, direction, t),
            Self::Drift {
                at,
                displacement,
                t_start,
                t_end,
                amplitude,
                period,
                direction,
            } => {
                Point3::from(*at)
                    + ramp_at(displacement, *t_start, *t_end, t)
                    + breathing_at(*amplitude, *period, direction, t)
            }
            Self::Waypoints { times, positions } => {
                let k = times.partition_point(|&ti| ti <= t);
                if k == 0 {
                    Point3::from(positions[0])
                } else if k == times.len() {
                    Point3::from(positions[k - 1])
                } else {
                    let s = smooth_fraction(t, times[k - 1], times[k]);
                    Point3::from(positions[k - 1]).lerp(&Point3::from(positions[k]), s)
                }
            }
        }
    }
}

/// The paper's wrist trajectory: a horizontal circle (Sec. V-A), optionally paused during holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WristCircle {
    /// Centre of the circle, world frame, m (default: 0.25 m above the origin).
    pub center: [f64; 3],
    /// Radius, m (default: 0.075, a 15 cm diameter).
    pub radius: f64,
    /// Time per revolution, s (default: 2).
    pub period: f64,
    /// Angle on the circle at t = 0, rad, measured from +x towards +y (default: 0).
    #[serde(default)]
    pub phase: f64,
    /// Intervals `[t0, t1]` during which the wrist is held still (default: none).
    #[serde(default)]
    pub holds: Vec<[f64; 2]>,
}

impl Default for WristCircle {
    fn default() -> Self {
        Self {
            center: [0.0, 0.0, 0.25],
            radius: 0.075,
            period: 2.0,
            phase: 0.0,
            holds: Vec::new(),
        }
    }
}

impl WristCircle {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), MotionError> {
        if !(self.radius > 0.0) {
            return Err(MotionError::Invalid {
                field: "radius",
                value: self.radius,
                requirement: "> 0",
            });
        }
        if !(self.period > 0.0) {
            return Err(MotionError::Invalid {
                field: "period",
                value: self.period,
                requirement: "> 0",
            });
        }
        if let Some(h) = self.holds.iter().find(|h| !(h[1] >= h[0])) {
            return Err(MotionError::Invalid {
                field: "holds",
                value: h[1],
                requirement: "intervals [t0, t1] with t1 ≥ t0",
            });
        }
        Ok(())
    }

    /// Time spent moving up to `t`: `t` minus the held time before it.
    pub fn moving_time(&self, t: f64) -> f64 {
        let held: f64 = self
            .holds
            .iter()
            .map(|h| (t.min(h[1]) - h[0]).max(0.0))
            .sum();
        t - held
    }

    /// Wrist position at time `t`, world frame, m.
    pub fn position_world(&self, t: f64) -> Point3<f64> {
        let phase = self.phase + TAU * self.moving_time(t) / self.period;
        Point3::from(self.center) + Vector3::new(phase.cos(), phase.sin(), 0.0) * self.radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_moves_linearly_between_its_times() {
        let m = IncisionMotion::Ramp {
            at: [0.0; 3],
            displacement: [0.05, 0.0, 0.0],
            t_start: 10.0,
            t_end: 12.0,
        };
        assert_eq!(m.position_world(9.0).x, 0.0);
        assert!((m.position_world(11.0).x - 0.025).abs() < 1e-15);
        assert_eq!(m.position_world(13.0).x, 0.05);
    }

    #[test]
    fn a_drift_is_its_ramp_plus_its_breathing() {
        let (at, d, t0, t1) = ([0.1, 0.0, 0.0], [0.0, 0.03, 0.0], 1.0, 1.5);
        let (a, period, dir) = (0.002, 4.0, [0.0, 0.0, 2.0]);
        let drift = IncisionMotion::Drift {
            at,
            displacement: d,
            t_start: t0,
            t_end: t1,
            amplitude: a,
            period,
            direction: dir,
        };
        drift.validate().expect("valid");
        let ramp = IncisionMotion::Ramp {
            at,
            displacement: d,
            t_start: t0,
            t_end: t1,
        };
        let breathing = IncisionMotion::Breathing {
            at: [0.0; 3],
            amplitude: a,
            period,
            direction: dir,
        };
        for t in [0.0, 0.7, 1.0, 1.2, 1.5, 2.9, 10.0] {
            let sum = ramp.position_world(t) + breathing.position_world(t).coords;
            assert!((drift.position_world(t) - sum).norm() < 1e-15, "t = {t}");
        }
        // Its mean moved by the displacement; shifted, every position moves.
        assert!((drift.position_world(3.0).y - 0.03).abs() < 1e-15);
        let by = Vector3::new(0.0, 0.0, 0.01);
        let s = drift.shifted(&by);
        assert!((s.position_world(1.2) - drift.position_world(1.2) - by).norm() < 1e-15);
        let bad = IncisionMotion::Drift {
            at,
            displacement: d,
            t_start: t1,
            t_end: t0,
            amplitude: a,
            period,
            direction: dir,
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn waypoints_interpolate_and_hold() {
        let m = IncisionMotion::Waypoints {
            times: vec![1.0, 2.0],
            positions: vec![[0.0; 3], [0.0, 0.02, 0.0]],
        };
        m.validate().expect("valid");
        assert_eq!(m.position_world(0.0).y, 0.0);
        assert!((m.position_world(1.5).y - 0.01).abs() < 1e-15);
        assert_eq!(m.position_world(5.0).y, 0.02);
    }

    #[test]
    fn breathing_has_its_amplitude_and_period() {
        let m = IncisionMotion::Breathing {
            at: [0.0; 3],
            amplitude: 0.004,
            period: 4.0,
            direction: [0.0, 0.0, 2.0],
        };
        assert!((m.position_world(1.0).z - 0.004).abs() < 1e-15);
        assert!(m.position_world(2.0).z.abs() < 1e-15);
    }

    #[test]
    fn hold_freezes_the_wrist() {
        let c = WristCircle {
            holds: vec![[10.0, 13.0]],
            ..WristCircle::default()
        };
        assert_eq!(c.position_world(10.0), c.position_world(12.5));
        // After the hold the wrist carries on from where it stopped: 13.5 s is 10.5 s of motion.
        assert_eq!(
            c.position_world(13.5),
            WristCircle::default().position_world(10.5)
        );
        // One revolution per period while moving.
        assert!((c.position_world(2.0) - c.position_world(0.0)).norm() < 1e-12);
    }

    #[test]
    fn bad_motions_are_named() {
        let m = IncisionMotion::Ramp {
            at: [0.0; 3],
            displacement: [0.05, 0.0, 0.0],
            t_start: 2.0,
            t_end: 1.0,
        };
        assert!(m.validate().expect_err("bad").to_string().contains("t_end"));
    }
}
