//! The paper's gesture by a simulated subject (Sec. V-D): start with the instrument
//! perpendicular to the wall and touching it, slide sideways keeping soft contact (inserting
//! deeper to follow the wall), stop when fully inserted or when the contact becomes unsafe.

use super::{
    HandAction, HandAgent, HandPhase, Impedance, Perception, StopCriterion, StopLatch, StopReason,
    UnsafeWatch,
};
use crate::fixtures::Fixture;
use crate::haptics::VirtualWall;
use crate::range::NonNegative;
use fulcrum_estimation::ParamError;
use nalgebra::{Point3, Unit, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};

/// A simulated subject: the hand's mechanics and habits (a subject is this plus a seed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Subject {
    /// Arm stiffness at the handle, N/m (default: 400; human arms hold 200–1000 N/m).
    pub stiffness: f64,
    /// Arm damping at the handle, N·s/m (default: 20). Acts on the present velocity: muscle
    /// viscosity is mechanical, not a reaction.
    pub damping: f64,
    /// Reaction delay of the stiffness term: it pulls towards the target from where the handle
    /// was this long ago, s (default: 0.03, a spinal reflex).
    pub reaction_delay: f64,
    /// Physiological tremor, amplitude of the force on each axis, N (default: 0.2).
    pub tremor_amplitude: f64,
    /// Band of the tremor frequencies, Hz; each axis gets its own, drawn from the seed
    /// (default: [8, 12]).
    pub tremor_band_hz: [f64; 2],
    /// Sliding speed of the tip over the wall, m/s (default: 0.02).
    pub slide_speed: f64,
    /// How far below the wall the subject aims the tip to keep soft contact, m (default: 0.002).
    pub press_depth: f64,
}

impl Default for Subject {
    fn default() -> Self {
        Self {
            stiffness: 400.0,
            damping: 20.0,
            reaction_delay: 0.03,
            tremor_amplitude: 0.2,
            tremor_band_hz: [8.0, 12.0],
            slide_speed: 0.02,
            press_depth: 0.002,
        }
    }
}

/// The gesture's geometry and timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gesture {
    /// Direction of the slide over the wall, world frame (projected onto the wall; default:
    /// [0, 1, 0]).
    pub slide_direction: [f64; 3],
    /// Warm-up: the subject circles the handle about the axis first, so the estimators see
    /// motion, s (default: 3; 0 skips it).
    pub warmup: f64,
    /// Radius of the warm-up circle at the handle, m (default: 0.03).
    pub warmup_radius: f64,
    /// Period of one warm-up circle, s (default: 1).
    pub warmup_period: f64,
    /// Height of the tip above the wall during the warm-up, m (default: 0.02).
    pub warmup_clearance: f64,
    /// Time to bring the tip down onto the wall, s (default: 1).
    pub approach: f64,
    /// Time held in contact before sliding, s (default: 0.5).
    pub settle: f64,
    /// Time over which the slide reaches its speed, s (default: 0.5).
    pub slide_ramp: f64,
    /// Fully inserted: the handle this close to the incision, m (default: 0.03).
    pub min_outside: f64,
    /// The fixture whose surface the slide follows (its `name`; default: none, the wall's
    /// plane): the tip aims at the surface's first point below the slide's path along the
    /// wall's normal, pressed `press_depth` along the surface's normal there; where the path
    /// leaves the fixture, the wall's plane.
    pub surface: Option<String>,
}

impl Default for Gesture {
    fn default() -> Self {
        Self {
            slide_direction: [0.0, 1.0, 0.0],
            warmup: 3.0,
            warmup_radius: 0.03,
            warmup_period: 1.0,
            warmup_clearance: 0.02,
            approach: 1.0,
            settle: 0.5,
            slide_ramp: 0.5,
            min_outside: 0.03,
            surface: None,
        }
    }
}

/// The scripted subject.
#[derive(Debug, Clone)]
pub struct ScriptedHand {
    subject: Subject,
    gesture: Gesture,
    impedance: Impedance,
    /// Depth of the wall plane below the incision along its normal, m.
    wall_depth: f64,
    normal: Unit<Vector3<f64>>,
    slide: Unit<Vector3<f64>>,
    side: Vector3<f64>,
    length: f64,
    dt: f64,
    tremor: [(f64, f64); 3],
    delayed: VecDeque<Point3<f64>>,
    delay_steps: usize,
    watch: UnsafeWatch,
    t_start: Option<f64>,
    last_target: Option<Point3<f64>>,
    stopped: StopLatch,
    /// The fixture the slide follows ([`ScriptedHand::following`]).
    surface: Option<Fixture>,
}

/// The subject's and the gesture's values in range: the tremor band `0 < low <= high`, the
/// rates and durations that divide > 0, the rest ≥ 0.
fn check_values(subject: &Subject, gesture: &Gesture) -> Result<(), ParamError> {
    let [lo, hi] = subject.tremor_band_hz;
    if !(lo > 0.0 && hi >= lo) {
        return Err(ParamError::OutOfRange {
            field: "agent.subject.tremor_band_hz",
            value: lo,
            requirement: "0 < low <= high",
        });
    }
    for (field, v) in [
        ("agent.subject.stiffness", subject.stiffness),
        ("agent.subject.slide_speed", subject.slide_speed),
        ("agent.gesture.warmup_period", gesture.warmup_period),
        ("agent.gesture.approach", gesture.approach),
        ("agent.gesture.slide_ramp", gesture.slide_ramp),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(ParamError::OutOfRange {
                field,
                value: v,
                requirement: "> 0",
            });
        }
    }
    for (field, v) in [
        ("agent.subject.damping", subject.damping),
        ("agent.subject.reaction_delay", subject.reaction_delay),
        ("agent.subject.tremor_amplitude", subject.tremor_amplitude),
        ("agent.subject.press_depth", subject.press_depth),
        ("agent.gesture.warmup", gesture.warmup),
        ("agent.gesture.warmup_radius", gesture.warmup_radius),
        ("agent.gesture.warmup_clearance", gesture.warmup_clearance),
        ("agent.gesture.settle", gesture.settle),
        ("agent.gesture.min_outside", gesture.min_outside),
    ] {
        if !NonNegative::contains(v) {
            return Err(ParamError::OutOfRange {
                field,
                value: v,
                requirement: NonNegative::REQUIREMENT,
            });
        }
    }
    Ok(())
}

/// Each axis's tremor, drawn from `seed`: a frequency in the band `[lo, hi]`, Hz, and a
/// phase, rad.
fn draw_tremor([lo, hi]: [f64; 2], seed: u64) -> [(f64, f64); 3] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x68a4_d5c3_7e1f_0b29);
    std::array::from_fn(|_| {
        let f = if hi > lo {
            rng.random_range(lo..hi)
        } else {
            lo
        };
        (f, rng.random_range(0.0..TAU))
    })
}

impl ScriptedHand {
    /// A subject doing the gesture on `wall` through the incision at `incision_world` (the
    /// wall depth is taken there), with an instrument of `length` m, at control period `dt`;
    /// `seed` draws the tremor.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        subject: Subject,
        gesture: Gesture,
        stop: StopCriterion,
        wall: &VirtualWall,
        incision_world: &Point3<f64>,
        length: f64,
        dt: f64,
        seed: u64,
    ) -> Result<Self, ParamError> {
        let normal = wall.normal_world;
        let wall_depth = (incision_world - wall.point_world).dot(&normal);
        if !(wall_depth > 0.0 && wall_depth + subject.press_depth < length - gesture.min_outside) {
            return Err(ParamError::OutOfRange {
                field: "virtual_wall.depth_below_incision",
                value: wall_depth,
                requirement: "positive and reachable by the instrument",
            });
        }
        let d = Vector3::from(gesture.slide_direction);
        let in_plane = d - normal.into_inner() * d.dot(&normal);
        let slide = Unit::try_new(in_plane, 1e-9).ok_or(ParamError::OutOfRange {
            field: "agent.gesture.slide_direction",
            value: d.norm(),
            requirement: "a direction not along the wall normal",
        })?;
        let side = normal.cross(&slide);
        check_values(&subject, &gesture)?;
        let tremor = draw_tremor(subject.tremor_band_hz, seed);
        let watch = UnsafeWatch::new(stop, dt)?;
        let delay_steps = (subject.reaction_delay / dt).round() as usize;
        Ok(Self {
            impedance: Impedance {
                stiffness: subject.stiffness,
                damping: subject.damping,
            },
            subject,
            gesture,
            wall_depth,
            normal,
            slide,
            side,
            length,
            dt,
            tremor,
            delayed: VecDeque::with_capacity(delay_steps + 1),
            delay_steps,
            watch,
            t_start: None,
            last_target: None,
            stopped: StopLatch::default(),
            surface: None,
        })
    }

    /// The same subject sliding along `surface` (placed in the world) instead of the wall's
    /// plane ([`Gesture::surface`]).
    pub fn following(mut self, surface: Fixture) -> Self {
        self.surface = Some(surface);
        self
    }

    /// Start of the slide, s after the hand's first step.
    pub fn slide_start(&self) -> f64 {
        self.gesture.warmup + self.gesture.approach + self.gesture.settle
    }

    /// The phase at `tau` s after the first step.
    fn phase_at(&self, tau: f64) -> HandPhase {
        let g = &self.gesture;
        if tau < g.warmup {
            HandPhase::Warmup
        } else if tau < g.warmup + g.approach {
            HandPhase::Approach
        } else if tau < self.slide_start() {
            HandPhase::Settle
        } else {
            HandPhase::Slide
        }
    }

    /// Distance slid along the wall at `tau` (smooth start, then constant speed), m.
    fn slide_distance(&self, tau: f64) -> f64 {
        let s = (tau - self.slide_start()).max(0.0);
        let (v, ramp) = (self.subject.slide_speed, self.gesture.slide_ramp);
        if s < ramp {
            v * s * s / (2.0 * ramp)
        } else {
            v * (s - 0.5 * ramp)
        }
    }

    /// The tip the subject aims at while sliding, for an incision at `incision`.
    fn slide_tip(&self, tau: f64, incision: &Point3<f64>) -> Point3<f64> {
        let along = self.slide.into_inner() * self.slide_distance(tau);
        if let Some(surface) = &self.surface {
            // Down from the incision's level above the path point, onto the surface.
            let down = -self.normal;
            if let Some((on, normal)) = surface.cast_ray(&(incision + along), &down, self.length) {
                return on - normal.into_inner() * self.subject.press_depth;
            }
        }
        incision - self.normal.into_inner() * (self.wall_depth + self.subject.press_depth) + along
    }

    /// The handle on the line from `tip` through the incision, an instrument's length from it.
    fn handle_for_tip(&self, tip: &Point3<f64>, incision: &Point3<f64>) -> Point3<f64> {
        let to_incision = incision - tip;
        tip + to_incision * (self.length / to_incision.norm())
    }

    /// Where the subject wants the handle at `tau` s, for an incision at `incision`.
    fn handle_target(&self, tau: f64, incision: &Point3<f64>) -> Point3<f64> {
        let g = &self.gesture;
        let n = self.normal.into_inner();
        let contact = self.length - self.wall_depth - self.subject.press_depth;
        match self.phase_at(tau) {
            HandPhase::Warmup => {
                let above = self.length - (self.wall_depth - g.warmup_clearance);
                // The radius swells and shrinks (sin²) so the circle starts and ends on the axis.
                let r = g.warmup_radius * (PI * tau / g.warmup).sin().powi(2);
                let a = TAU * tau / g.warmup_period;
                incision + n * above + (self.slide.into_inner() * a.cos() + self.side * a.sin()) * r
            }
            HandPhase::Approach | HandPhase::Settle => {
                let above = self.length - (self.wall_depth - g.warmup_clearance);
                let b = ((tau - g.warmup) / g.approach).clamp(0.0, 1.0);
                let smooth = b * b * (3.0 - 2.0 * b);
                if self.surface.is_some() {
                    // Down onto where the slide starts on the surface.
                    let start = self.slide_tip(self.slide_start(), incision);
                    let from = incision + n * above;
                    from + (self.handle_for_tip(&start, incision) - from) * smooth
                } else {
                    incision + n * (above + smooth * (contact - above))
                }
            }
            _ => self.handle_for_tip(&self.slide_tip(tau, incision), incision),
        }
    }

    fn tremor_force(&self, t: f64) -> Vector3<f64> {
        let a = self.subject.tremor_amplitude;
        Vector3::from_fn(|i, _| a * (TAU * self.tremor[i].0 * t + self.tremor[i].1).sin())
    }
}

impl HandAgent for ScriptedHand {
    fn act(&mut self, p: &Perception) -> HandAction {
        if self.stopped.reason().is_some() {
            return HandAction::idle();
        }
        let t0 = *self.t_start.get_or_insert(p.t);
        let tau = p.t - t0;
        let phase = self.phase_at(tau);
        // The vibration measure runs all along (its filters settle before the slide).
        let in_slide = (phase == HandPhase::Slide).then(|| tau - self.slide_start());
        let unsafe_stop = self.watch.push(p, in_slide);
        if phase == HandPhase::Slide {
            let tip = self.slide_tip(tau, &p.incision_world);
            if (p.incision_world - tip).norm() >= self.length - self.gesture.min_outside {
                return self.stopped.stop(StopReason::FullyInserted);
            }
            if let Some(reason) = unsafe_stop {
                return self.stopped.stop(reason);
            }
        }
        self.delayed.push_back(p.handle_world);
        while self.delayed.len() > self.delay_steps + 1 {
            self.delayed.pop_front();
        }
        let seen = self.delayed.front().copied().unwrap_or(p.handle_world);
        let target = self.handle_target(tau, &p.incision_world);
        let h = 0.5 * self.dt;
        let velocity = (self.handle_target(tau + h, &p.incision_world)
            - self.handle_target((tau - h).max(0.0), &p.incision_world))
            / (tau + h - (tau - h).max(0.0));
        self.last_target = Some(target);
        // Stiffness on the delayed position, damping on the present velocity.
        let force = (target - seen) * self.impedance.stiffness
            + (velocity - p.handle_velocity_world) * self.impedance.damping
            + self.tremor_force(p.t);
        HandAction {
            force_world: force,
            phase,
            stop: None,
        }
    }

    fn target_world(&self) -> Option<Point3<f64>> {
        self.last_target
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand(stop: StopCriterion) -> ScriptedHand {
        let wall = VirtualWall {
            point_world: Point3::new(0.0, 0.0, -0.075),
            normal_world: Vector3::z_axis(),
            stiffness: 2000.0,
            damping: 0.0,
        };
        ScriptedHand::new(
            Subject::default(),
            Gesture::default(),
            stop,
            &wall,
            &Point3::origin(),
            0.4,
            1e-3,
            7,
        )
        .expect("valid")
    }

    fn perception(t: f64, force: Vector3<f64>) -> Perception {
        Perception {
            t,
            handle_world: Point3::new(0.0, 0.0, 0.323),
            handle_velocity_world: Vector3::zeros(),
            incision_world: Point3::origin(),
            haptic_force_world: force,
            tip_world: Point3::new(0.0, 0.0, -0.077),
        }
    }

    /// Drives the hand with a synthetic haptic force: `amplitude` N at `freq_hz` on y, over a
    /// steady 3 N push; returns when and why it stopped.
    fn run(amplitude: f64, freq_hz: f64, from: f64) -> Option<(f64, StopReason)> {
        let mut h = hand(StopCriterion::default());
        for k in 0..30_000 {
            let t = k as f64 * 1e-3;
            let osc = if t >= from {
                amplitude * (TAU * freq_hz * t).sin()
            } else {
                0.0
            };
            let a = h.act(&perception(t, Vector3::new(0.0, osc, 3.0)));
            if let Some(r) = a.stop {
                return Some((t, r));
            }
        }
        None
    }

    #[test]
    fn a_hand_following_a_ball_aims_at_its_surface_pressed_along_its_normal() {
        // A 5 cm ball whose top is on the wall's plane, 1.5 cm along the slide: over it the
        // aimed tip is press_depth inside the surface along the ball's normal (so at R − press
        // from the centre, closed form); past the ball's edge the path is the wall's plane.
        let r = 0.05;
        let centre = Point3::new(0.0, 0.015, -0.075 - r);
        let ball = Fixture::new(
            &crate::fixtures::FixtureShape::Ball { radius: r },
            &nalgebra::Isometry3::translation(centre.x, centre.y, centre.z),
        )
        .expect("a ball");
        let plane = hand(StopCriterion::default());
        let h = hand(StopCriterion::default()).following(ball);
        let press = h.subject.press_depth;
        let incision = Point3::origin();
        // At the start of the slide the tip is on the ball's upslope, below the plane's start.
        let start = h.slide_tip(h.slide_start(), &incision);
        assert!(
            ((start - centre).norm() - (r - press)).abs() < 1e-12,
            "{start}"
        );
        assert!(start.z < plane.slide_tip(plane.slide_start(), &incision).z);
        let mut over = 0;
        for k in 0..400 {
            let tau = h.slide_start() + k as f64 * 0.01;
            let along = h.slide_distance(tau);
            let tip = h.slide_tip(tau, &incision);
            if (along - centre.y).abs() < r - 1e-6 {
                over += 1;
                assert!(
                    ((tip - centre).norm() - (r - press)).abs() < 1e-12,
                    "{tau}: {tip}"
                );
                // On the slide's vertical plane, at the path's point.
                assert!(tip.x.abs() < 1e-12);
            } else {
                assert_eq!(tip, plane.slide_tip(tau, &incision), "{tau}");
            }
            // The handle stays on the line through the incision, an instrument's length away.
            let handle = h.handle_target(tau, &incision);
            assert!(((handle - tip).norm() - 0.4).abs() < 1e-12);
            assert!(
                (handle - tip)
                    .normalize()
                    .dot(&(incision - tip).normalize())
                    > 1.0 - 1e-12
            );
        }
        assert!(over > 100, "{over} points over the ball");
        // The approach ends where the slide starts, continuously.
        let before = h.handle_target(h.slide_start() - 1e-9, &incision);
        let after = h.handle_target(h.slide_start(), &incision);
        assert!((before - after).norm() < 1e-6, "{before} {after}");
    }

    #[test]
    fn the_stop_is_reported_once_with_its_own_reason_then_the_hand_is_idle() {
        // Regression: a stopped hand used to report `FullyInserted` on every later step,
        // whatever had stopped it.
        let mut h = hand(StopCriterion::default());
        let mut first = None;
        let mut k = 0;
        while first.is_none() {
            let t = k as f64 * 1e-3;
            let osc = if t >= 6.0 {
                2.0 * (TAU * 20.0 * t).sin()
            } else {
                0.0
            };
            first = h.act(&perception(t, Vector3::new(0.0, osc, 3.0))).stop;
            k += 1;
        }
        assert!(
            matches!(first, Some(StopReason::Unsafe { .. })),
            "{first:?}"
        );
        for j in 0..10 {
            let a = h.act(&perception((k + j) as f64 * 1e-3, Vector3::zeros()));
            assert_eq!((a.stop, a.phase), (None, HandPhase::Done));
            assert_eq!(a.force_world, Vector3::zeros());
        }
    }

    #[test]
    fn an_oscillation_above_threshold_in_band_stops_the_subject() {
        // Slide starts at 4.5 s; a 20 Hz, 2 N oscillation (RMS 1.41 N > 1 N) from 6 s on.
        let (t, r) = run(2.0, 20.0, 6.0).expect("stopped");
        match r {
            StopReason::Unsafe { value, threshold } => {
                assert!(value > threshold && threshold == 1.0);
            }
            other => panic!("{other:?}"),
        }
        // The 0.2 s window must fill to RMS 1 N: a fraction of the window after onset.
        assert!((6.0..6.25).contains(&t), "{t}");
    }

    #[test]
    fn below_threshold_out_of_band_or_before_the_slide_it_carries_on_to_full_insertion() {
        // 20 Hz at RMS 0.85 N < 1 N; 1 Hz at 10 N (slow motion, not vibration); 20 Hz at 2 N
        // during the warm-up only (the criterion applies while sliding).
        for (amplitude, freq, from) in [(1.2, 20.0, 6.0), (10.0, 1.0, 6.0)] {
            let (_, r) = run(amplitude, freq, from).expect("stops at full insertion");
            assert_eq!(r, StopReason::FullyInserted, "{amplitude} N at {freq} Hz");
        }
        let mut h = hand(StopCriterion::default());
        for k in 0..4000 {
            let t = k as f64 * 1e-3;
            let a = h.act(&perception(
                t,
                Vector3::new(0.0, 2.0 * (TAU * 20.0 * t).sin(), 0.0),
            ));
            assert!(a.stop.is_none(), "stopped at {t} before the slide");
        }
    }

    #[test]
    fn full_insertion_is_reached_at_the_predicted_distance() {
        // The tip aims at 7.7 cm below the incision; the handle 3 cm out leaves 37 cm of
        // instrument inside: s = √(0.37² − 0.077²) = 0.3619 m. At 2 cm/s after a 0.5 s ramp the
        // slide takes s/v + ramp/2 = 18.35 s, plus 4.5 s before it.
        let (t, r) = run(0.0, 20.0, 0.0).expect("stopped");
        assert_eq!(r, StopReason::FullyInserted);
        let expected = 4.5 + (0.37f64.powi(2) - 0.077f64.powi(2)).sqrt() / 0.02 + 0.25;
        assert!((t - expected).abs() < 2e-3, "{t} vs {expected}");
    }

    #[test]
    fn the_handle_target_keeps_the_instrument_through_the_incision_at_the_tip_target() {
        let h = hand(StopCriterion::default());
        let inc = Point3::new(0.01, -0.02, 0.0);
        for tau in [5.0, 8.0, 12.0] {
            let tip = h.slide_tip(tau, &inc);
            let w = h.handle_target(tau, &inc);
            assert!(((w - tip).norm() - 0.4).abs() < 1e-12);
            // The incision lies on the segment handle–tip.
            let u = (tip - w).normalize();
            let miss = (inc - w) - u * (inc - w).dot(&u);
            assert!(miss.norm() < 1e-12);
            assert!((tip.z - (-0.077)).abs() < 1e-12);
        }
    }
}
