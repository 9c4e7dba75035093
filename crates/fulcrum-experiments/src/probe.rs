//! `fulcrum probe-wall`: a virtual bench test of a scene's body wall. The instrument is driven
//! through a prescribed lateral deflection at the incision — ramp and hold, a sine, steps: the
//! protocols of a tissue tester — and the wall's force is recorded, so that simulated and
//! measured force–deflection curves compare directly (and `fulcrum fit-wall` can read either).
//!
//! The probe is position-controlled, as a bench stage is: the shaft, along the scene's instrument
//! axis at its start, is displaced sideways at the incision by δ(t) along `direction`, and the
//! scene's whole `[body_wall]` (the same `BodyWall` code, control period and substeps as the
//! world's) is evaluated and advanced on that motion. The arm plays no part: a bench test
//! measures the wall, not the robot holding the probe.

use crate::ExperimentError;
use fulcrum_sim::body_wall::{BodyWallSection, ShaftState};
use nalgebra::{Point3, Unit, Vector3};
use serde::Serialize;

/// The most samples a probe records.
pub const MAX_PROBE_SAMPLES: usize = 10_000_000;

/// The most physics steps (samples × substeps) a probe takes: about 20 s of work here.
pub const MAX_PROBE_STEPS: f64 = 1e8;

/// A prescribed deflection against time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Protocol {
    /// A ramp to `amplitude` over `ramp` s, held for `hold` s (relaxation).
    RampHold {
        /// m.
        amplitude: f64,
        /// s.
        ramp: f64,
        /// s.
        hold: f64,
    },
    /// `amplitude · sin(2π f t)` for `cycles` periods.
    Sine {
        /// m.
        amplitude: f64,
        /// Hz.
        frequency: f64,
        /// Periods.
        cycles: f64,
    },
    /// `count` equal steps up to `amplitude`, each reached over `ramp` s and held `hold` s.
    Steps {
        /// m.
        amplitude: f64,
        /// Number of steps.
        count: u32,
        /// s.
        ramp: f64,
        /// s.
        hold: f64,
    },
}

impl Protocol {
    /// Its length, s.
    pub fn duration(&self) -> f64 {
        match *self {
            Self::RampHold { ramp, hold, .. } => ramp + hold,
            Self::Sine {
                frequency, cycles, ..
            } => cycles / frequency,
            Self::Steps {
                count, ramp, hold, ..
            } => f64::from(count) * (ramp + hold),
        }
    }

    /// The deflection and its rate at `t`, m and m/s.
    pub fn at(&self, t: f64) -> (f64, f64) {
        match *self {
            Self::RampHold {
                amplitude, ramp, ..
            } => {
                // The rate at the end of a step is the step's: inclusive at the corner.
                if t <= ramp {
                    (amplitude * t / ramp, amplitude / ramp)
                } else {
                    (amplitude, 0.0)
                }
            }
            Self::Sine {
                amplitude,
                frequency,
                ..
            } => {
                let w = 2.0 * std::f64::consts::PI * frequency;
                (amplitude * (w * t).sin(), amplitude * w * (w * t).cos())
            }
            Self::Steps {
                amplitude,
                count,
                ramp,
                hold,
            } => {
                let step = amplitude / f64::from(count);
                let period = ramp + hold;
                let k = (t / period).floor().min(f64::from(count) - 1.0).max(0.0);
                let within = t - k * period;
                if within <= ramp {
                    (step * (k + within / ramp), step / ramp)
                } else {
                    (step * (k + 1.0), 0.0)
                }
            }
        }
    }

    /// Checks the parameters; the error names the flag.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        let check = |flag: &str, v: f64, lo: f64, hi: f64, what: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(ExperimentError::param(
                    flag,
                    fulcrum_sim::scene::number_text(v),
                    what,
                ))
            }
        };
        let amplitude = match *self {
            Self::RampHold {
                amplitude,
                ramp,
                hold,
            } => {
                check("--ramp", ramp, 1e-4, 1e4, "in [1e-4, 1e4] s")?;
                check("--hold", hold, 0.0, 1e4, "in [0, 1e4] s")?;
                amplitude
            }
            Self::Sine {
                amplitude,
                frequency,
                cycles,
            } => {
                check("--frequency", frequency, 1e-3, 1e3, "in [0.001, 1000] Hz")?;
                check("--cycles", cycles, 0.1, 1e4, "in [0.1, 10000]")?;
                amplitude
            }
            Self::Steps {
                amplitude,
                count,
                ramp,
                hold,
            } => {
                check("--steps", f64::from(count), 1.0, 1000.0, "in [1, 1000]")?;
                check("--ramp", ramp, 1e-4, 1e4, "in [1e-4, 1e4] s")?;
                check("--hold", hold, 0.0, 1e4, "in [0, 1e4] s")?;
                amplitude
            }
        };
        check("--amplitude", amplitude, 1e-6, 0.05, "in [1e-6, 0.05] m")?;
        check(
            "duration",
            self.duration(),
            1e-3,
            1e5,
            "at most 1e5 s in all",
        )
    }
}

impl Protocol {
    /// Refuses a protocol the control period `dt` (s) cannot sample: a ramp shorter than one
    /// period, a sine at or above the Nyquist frequency `1/(2 dt)`.
    pub fn sampled_by(&self, dt: f64) -> Result<(), ExperimentError> {
        let (ramp, frequency) = match *self {
            Self::RampHold { ramp, .. } | Self::Steps { ramp, .. } => (Some(ramp), None),
            Self::Sine { frequency, .. } => (None, Some(frequency)),
        };
        if let Some(ramp) = ramp
            && ramp < dt
        {
            return Err(ExperimentError::param(
                "--ramp",
                fulcrum_sim::scene::number_text(ramp),
                &format!(
                    "at least the scene's dt = {} s (a shorter ramp is never sampled)",
                    fulcrum_sim::scene::number_text(dt)
                ),
            ));
        }
        if let Some(f) = frequency
            && f * 2.0 * dt >= 1.0
        {
            return Err(ExperimentError::param(
                "--frequency",
                fulcrum_sim::scene::number_text(f),
                &format!(
                    "below the Nyquist frequency of the scene's dt: 1/(2·{} s) = {} Hz",
                    fulcrum_sim::scene::number_text(dt),
                    fulcrum_sim::scene::number_text(0.5 / dt)
                ),
            ));
        }
        Ok(())
    }
}

impl ProbeSample {
    /// The probe CSV's header: the field names, in order (written even with no sample).
    pub const HEADER: &'static [&'static str] = &["t", "deflection", "velocity", "force"];
}

/// One sample of a probe run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProbeSample {
    /// s.
    pub t: f64,
    /// Lateral deflection along the probe direction, m.
    pub deflection: f64,
    /// Its rate, m/s.
    pub velocity: f64,
    /// The wall's force against the deflection (positive: pushing back), N.
    pub force: f64,
}

/// What a probe recorded: every sample up to the end of the protocol, or up to the step whose
/// force went non-finite (or beyond 1e9 N).
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeRun {
    /// One per control period, the finite ones.
    pub samples: Vec<ProbeSample>,
    /// The step (0-based) and time, s, at which the wall's force went non-finite or beyond
    /// 1e9 N: the probe stopped there (a wall too stiff or too nonlinear for `dt`).
    pub diverged: Option<(u64, f64)>,
}

/// Runs `protocol` on the wall of `section` with the control period `dt` and `substeps`, the
/// shaft along `axis_world` (wrist towards tip), displaced along `direction_world` (made ⟂ to
/// the axis). One sample per control period, at its end. The protocol must be one `dt` can
/// sample: a ramp of at least one period, a sine below the Nyquist frequency `1/(2 dt)`.
pub fn probe_wall(
    section: &BodyWallSection,
    protocol: &Protocol,
    dt: f64,
    substeps: usize,
    axis_world: Unit<Vector3<f64>>,
    direction_world: Vector3<f64>,
) -> Result<ProbeRun, ExperimentError> {
    protocol.validate()?;
    protocol.sampled_by(dt)?;
    let lateral = across(axis_world, direction_world)?;
    let steps = probe_steps(protocol, dt, substeps)?;
    let mut wall = section.build(axis_world);
    let sub_dt = dt / substeps as f64;
    // The wrist 0.25 m above the incision along the axis, moved sideways with the probe.
    let shaft = |t: f64| {
        let (d, v) = protocol.at(t);
        ShaftState {
            incision_world: Point3::origin(),
            incision_velocity_world: Vector3::zeros(),
            wrist_world: Point3::from(-axis_world.into_inner() * 0.25 + lateral.into_inner() * d),
            dir_world: axis_world,
            crossing_velocity_world: lateral.into_inner() * v,
            angular_velocity_world: Vector3::zeros(),
        }
    };
    let mut out = Vec::with_capacity(steps as usize);
    let mut t = 0.0;
    for k in 0..steps {
        for s in 0..substeps {
            let t_end = k as f64 * dt + (s + 1) as f64 * sub_dt;
            wall.advance(&shaft(t_end), sub_dt);
            t = t_end;
        }
        let state = shaft(t);
        // The force now, after the step (no step ahead).
        let force = wall.wrench(&state, 0.0).force_world;
        let (d, v) = protocol.at(t);
        let sample = ProbeSample {
            t,
            deflection: d,
            velocity: v,
            force: -force.dot(&lateral),
        };
        // Non-finite, or beyond any number a scene may hold (1e9): a wall too stiff for dt.
        if !(sample.force.abs() <= fulcrum_sim::scene::MAX_MAGNITUDE) {
            return Ok(ProbeRun {
                samples: out,
                diverged: Some((k, t)),
            });
        }
        out.push(sample);
    }
    Ok(ProbeRun {
        samples: out,
        diverged: None,
    })
}

/// The unit direction of `direction_world` across the axis: an error when it has no part
/// across it.
fn across(
    axis_world: Unit<Vector3<f64>>,
    direction_world: Vector3<f64>,
) -> Result<Unit<Vector3<f64>>, ExperimentError> {
    let lateral = direction_world - axis_world.into_inner() * direction_world.dot(&axis_world);
    Unit::try_new(lateral, 1e-9).ok_or_else(|| {
        ExperimentError::param(
            "--direction",
            format!("{direction_world:?}"),
            "a direction with a part across the instrument axis",
        )
    })
}

/// The samples of `protocol` at `dt` (at least one), refused beyond [`MAX_PROBE_SAMPLES`] or
/// [`MAX_PROBE_STEPS`] physics steps.
fn probe_steps(protocol: &Protocol, dt: f64, substeps: usize) -> Result<u64, ExperimentError> {
    let steps = (protocol.duration() / dt).round().max(1.0);
    if steps > MAX_PROBE_SAMPLES as f64 {
        return Err(ExperimentError::param(
            "duration / dt",
            format!("{steps:e} samples"),
            "at most 1e7 samples (shorten --hold, --cycles or --steps)",
        ));
    }
    let work = steps * substeps as f64;
    if work > MAX_PROBE_STEPS {
        return Err(ExperimentError::param(
            "duration / dt × physics_substeps",
            format!("{work:e} physics steps"),
            "at most 1e8 physics steps (shorten the protocol, or fewer substeps)",
        ));
    }
    Ok(steps as u64)
}

impl ProbeRun {
    /// What `fulcrum probe-wall` says of the probe of scene `name` with protocol `tag` lasting
    /// `duration` s: samples, peak and final force.
    pub fn summary_line(&self, name: &str, tag: &str, duration: f64) -> String {
        let peak = self
            .samples
            .iter()
            .map(|s| s.force)
            .fold(f64::MIN, f64::max);
        let last = self.samples.last().map_or(0.0, |s| s.force);
        format!(
            "{name}: {tag}, {} samples over {duration:.3} s, peak force {peak:.4} N, final {last:.4} N",
            self.samples.len(),
        )
    }

    /// Draws the force against the deflection to `png`, captioned `{name}: body wall, {tag}`.
    pub fn plot(
        &self,
        png: &std::path::Path,
        name: &str,
        tag: &str,
    ) -> Result<(), ExperimentError> {
        let curve: Vec<(f64, f64)> = self
            .samples
            .iter()
            .map(|s| (s.deflection, s.force))
            .collect();
        crate::plot::plot_xy(
            png,
            &format!("{name}: body wall, {tag}"),
            ("deflection [mm]", 1e3),
            ("force [N]", 1.0),
            &[(tag, curve)],
        )
    }
}
