//! The comanipulating hand (step 2 of the loop, ARCHITECTURE.md): what a person perceives in, a
//! force on the handle out. The handle is at the wrist point, so the hand's force moves the arm
//! without turning the passive wrist; the instrument follows through the incision.
//!
//! - [`ScriptedHand`]: the paper's gesture (Sec. V-D) by a simulated subject — an impedance with
//!   reaction delay and physiological tremor that slides the tip over the wall and stops when
//!   fully inserted or when the contact feels unsafe ([`VibrationMonitor`]).
//! - [`ReplayHand`]: a recorded hand (CSV of time and force or target).
//! - [`LiveHand`]: hand commands streamed over UDP (see [`live`] for the message format).

pub mod live;
mod replay;
mod scripted;
mod vibration;

pub use live::{LiveHand, LiveSection, LiveStats, StateMessage};
pub use replay::{END_PHASE, ReplayError, ReplayHand};
pub use scripted::{Gesture, ScriptedHand, Subject};
pub use vibration::{StopCriterion, StopSignal, UnsafeWatch, VibrationMonitor};

use crate::error::{Fields, SceneError};
use crate::haptics::VirtualWall;
use crate::range::{NonNegative, located, tagged};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `[agent]`: the hand (`kind = "scripted"`, `"replay"` or `"live"` beside the kind's fields).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum AgentSection {
    /// The paper's gesture by a simulated subject (needs `[virtual_wall]`).
    Scripted(ScriptedSection),
    /// A recorded hand (CSV: `t` and `force_x,force_y,force_z` or `target_x,target_y,target_z`).
    Replay(ReplaySection),
    /// Hand commands over UDP (format in `fulcrum_sim::agent::live`).
    Live(LiveSection),
}

impl<'de> Deserialize<'de> for AgentSection {
    /// By `kind`, keeping the path of a failing field (`agent.stiffness`).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        tagged(
            d,
            "kind",
            &["scripted", "replay", "live"],
            |kind, rest| match kind {
                "scripted" => Some(located(rest).map(Self::Scripted)),
                "replay" => Some(located(rest).map(Self::Replay)),
                "live" => Some(located(rest).map(Self::Live)),
                _ => None,
            },
        )
    }
}

/// `[agent] kind = "scripted"`: the subject, the gesture and when it stops.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedSection {
    /// The subject's mechanics and habits.
    #[serde(default)]
    pub subject: Subject,
    /// The gesture.
    #[serde(default)]
    pub gesture: Gesture,
    /// When the subject stops.
    #[serde(default)]
    pub stop: StopCriterion,
}

/// `[agent] kind = "replay"`: a recorded hand.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplaySection {
    /// The recording, relative to the scene file.
    pub file: PathBuf,
    /// Stiffness pulling the handle to a recorded target, N/m (default: 400).
    #[serde(default = "default_hand_stiffness")]
    pub stiffness: NonNegative,
    /// Damping, N·s/m (default: 20).
    #[serde(default = "default_hand_damping")]
    pub damping: NonNegative,
}

impl ReplaySection {
    /// Replaying `file` with the default impedance.
    pub fn new(file: impl Into<PathBuf>) -> Self {
        Self {
            file: file.into(),
            stiffness: default_hand_stiffness(),
            damping: default_hand_damping(),
        }
    }
}

pub(crate) fn default_hand_stiffness() -> NonNegative {
    NonNegative::of(400.0)
}
pub(crate) fn default_hand_damping() -> NonNegative {
    NonNegative::of(20.0)
}

/// What a hand is built against: the scene's wall, incision, instrument and timing.
#[derive(Debug, Clone, Copy)]
pub struct HandContext<'a> {
    /// The scene file (relative recordings resolve against its folder; errors name it).
    pub scene_path: &'a Path,
    /// The virtual wall, if the scene has one.
    pub wall: Option<&'a VirtualWall>,
    /// The scene's fixtures, placed (a gesture may follow one's surface).
    pub fixtures: &'a [crate::fixtures::FixtureRenderer],
    /// The incision at t = 0, m.
    pub incision0_world: Point3<f64>,
    /// Instrument length, m.
    pub instrument_length: f64,
    /// Control period, s.
    pub dt: f64,
    /// The scene's seed.
    pub seed: u64,
    /// The live hand's address, parsed when the scene was compiled.
    pub live_address: Option<std::net::SocketAddr>,
}

/// Why a hand could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HandError {
    /// A value of the section (the subject's, with its field).
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The hand's recording (`agent.file`), named with the scene that refers to it.
    #[error("{scene}: agent.file = {file:?}: {error}")]
    Replay {
        /// The scene file.
        scene: PathBuf,
        /// `agent.file` as written in the scene.
        file: String,
        /// What is wrong with the recording (its path, line and column).
        error: Box<ReplayError>,
    },
    /// The live hand's socket.
    #[error("{scene}: agent.address = {address:?}: {message}")]
    Live {
        /// The scene file.
        scene: PathBuf,
        /// The address.
        address: String,
        /// What the socket said.
        message: String,
    },
}

impl AgentSection {
    /// Checks what the range types cannot: a live hand's address (`agent.address`) and the
    /// unsafe-contact criterion (`agent.stop`, at control period `dt`); the subject's own values
    /// are checked where the hand is built ([`ScriptedHand::new`], with the field names).
    pub fn validate(&self, f: &Fields<'_>, dt: f64) -> Result<(), SceneError> {
        // The unsafe-contact criterion, whether or not a live hand uses it: a scene holds no
        // invalid numbers (and `check-scene`, which builds no live hand, refuses what `run`
        // would).
        let stop = match self {
            AgentSection::Scripted(s) => Some(&s.stop),
            AgentSection::Live(l) => Some(&l.stop),
            AgentSection::Replay(_) => None,
        };
        if let Some(stop) = stop {
            UnsafeWatch::new(*stop, dt)
                .map_err(|e| f.invalid(e.field(), e.value_text(), e.requirement()))?;
        }
        if let AgentSection::Live(live) = self {
            // Colgate & Schenkel's bound for a virtual coupling held for one period: below it the
            // coupling generates energy (a device held still chatters at the force clamp).
            let (k, b) = (live.coupling_stiffness.get(), live.coupling_damping.get());
            if k > 0.0 && !(b > k * dt / 2.0) {
                return Err(f.invalid(
                    "agent.coupling_damping",
                    format!(
                        "{} N·s/m, at or below coupling_stiffness · dt / 2 = {} N·s/m",
                        crate::range::number_text(b),
                        crate::range::number_text(k * dt / 2.0)
                    ),
                    "above coupling_stiffness · dt / 2: the virtual coupling's passivity bound at the scene's time step",
                ));
            }
        }
        match self {
            AgentSection::Live(live) => match live.address.parse::<std::net::SocketAddr>() {
                Err(_) => Err(f.invalid(
                    "agent.address",
                    format!("{:?}", live.address),
                    "an IP address and port, e.g. \"127.0.0.1:7070\"",
                )),
                Ok(a) if !a.ip().is_loopback() && !live.allow_remote => Err(f.invalid(
                    "agent.address",
                    format!("{:?}", live.address),
                    "a loopback address (127.0.0.1, ::1), or set agent.allow_remote = true to listen on the network",
                )),
                Ok(_) => Ok(()),
            },
            _ => Ok(()),
        }
    }

    /// The hand this section describes.
    pub fn build(&self, ctx: &HandContext<'_>) -> Result<Box<dyn HandAgent>, HandError> {
        match self {
            AgentSection::Scripted(s) => build_scripted(s, ctx),
            AgentSection::Replay(r) => build_replay(r, ctx),
            AgentSection::Live(live) => build_live(live, ctx),
        }
    }

    /// How far above the wall the gesture's warm-up keeps the tip, m (the start pose of a hand
    /// scene without a target).
    pub fn warmup_clearance(&self) -> f64 {
        match self {
            AgentSection::Scripted(s) => s.gesture.warmup_clearance,
            _ => Gesture::default().warmup_clearance,
        }
    }
}

/// A section's value error as the scene's error (its file, field and value).
fn invalid_in(scene_path: &Path) -> impl Fn(fulcrum_estimation::ParamError) -> SceneError + '_ {
    move |e| SceneError::Invalid {
        path: scene_path.to_owned(),
        field: e.field().to_string(),
        value: e.value_text(),
        requirement: e.requirement(),
    }
}

/// The scripted subject, following a fixture's surface where the gesture names one.
fn build_scripted(
    s: &ScriptedSection,
    ctx: &HandContext<'_>,
) -> Result<Box<dyn HandAgent>, HandError> {
    let Some(wall) = ctx.wall else {
        unreachable!("validate() requires a [virtual_wall] with a scripted hand")
    };
    let hand = ScriptedHand::new(
        s.subject,
        s.gesture.clone(),
        s.stop,
        wall,
        &ctx.incision0_world,
        ctx.instrument_length,
        ctx.dt,
        ctx.seed,
    )
    .map_err(invalid_in(ctx.scene_path))?;
    Ok(match &s.gesture.surface {
        Some(name) => {
            let Some(f) = ctx.fixtures.iter().find(|f| f.name() == name) else {
                unreachable!("validate() requires agent.gesture.surface to name a fixture")
            };
            Box::new(hand.following(f.fixture().clone()))
        }
        None => Box::new(hand),
    })
}

/// A recorded hand, its file relative to the scene's folder.
fn build_replay(r: &ReplaySection, ctx: &HandContext<'_>) -> Result<Box<dyn HandAgent>, HandError> {
    let scene_path = ctx.scene_path;
    let path = scene_path
        .parent()
        .unwrap_or_else(|| Path::new("."))
        .join(&r.file);
    let imp = Impedance {
        stiffness: r.stiffness.get(),
        damping: r.damping.get(),
    };
    let hand = ReplayHand::from_csv(&path, Some(imp)).map_err(|error| HandError::Replay {
        scene: scene_path.to_owned(),
        file: r.file.display().to_string(),
        error: Box::new(error),
    })?;
    Ok(Box::new(hand))
}

/// A live hand, its socket bound (its fields checked first: a bad one is the scene's error).
fn build_live(live: &LiveSection, ctx: &HandContext<'_>) -> Result<Box<dyn HandAgent>, HandError> {
    let live_err = |message: String| HandError::Live {
        scene: ctx.scene_path.to_owned(),
        address: live.address.clone(),
        message,
    };
    // Parsed (and checked) when the scene was compiled.
    let addr = ctx
        .live_address
        .ok_or_else(|| live_err("not an IP address and port".into()))?;
    // Checked before the socket is bound: a bad field is the scene's error.
    let watch = if live.unsafe_stop {
        Some(UnsafeWatch::new(live.stop, ctx.dt).map_err(invalid_in(ctx.scene_path))?)
    } else {
        None
    };
    let mut hand = LiveHand::bind(
        addr,
        Impedance {
            stiffness: live.stiffness.get(),
            damping: live.damping.get(),
        },
        std::time::Duration::from_secs_f64(live.stale_after.get()),
        std::time::Duration::from_secs_f64(live.wait_first.get()),
    )
    .map_err(|e| live_err(e.to_string()))?
    .with_max_force(live.max_force.get())
    .with_coupling(Impedance {
        stiffness: live.coupling_stiffness.get(),
        damping: live.coupling_damping.get(),
    })
    .with_max_handle_speed(live.max_handle_speed.get())
    .with_reply_every(u64::from(live.reply_every))
    .with_passivity(ctx.dt, live.passivity_controller);
    if let Some(w) = watch {
        hand = hand.with_unsafe_stop(w);
    }
    Ok(Box::new(hand))
}

/// What the hand perceives at the start of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perception {
    /// Time, s.
    pub t: f64,
    /// The handle (the wrist point), world frame, m.
    pub handle_world: Point3<f64>,
    /// Its velocity, m/s.
    pub handle_velocity_world: Vector3<f64>,
    /// The incision, as the person sees the port, m.
    pub incision_world: Point3<f64>,
    /// The force the robot renders at the handle for the virtual wall (what the hand feels of
    /// the wall), N.
    pub haptic_force_world: Vector3<f64>,
    /// The instrument tip, as the person sees it on the endoscope, m.
    pub tip_world: Point3<f64>,
}

/// The world after a step, as a hand with a device is told it ([`Device::feedback`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandFeedback {
    /// Time at the end of the step, s.
    pub t: f64,
    /// The handle (the wrist point), m.
    pub handle_world: Point3<f64>,
    /// Its velocity, m/s.
    pub handle_velocity_world: Vector3<f64>,
    /// The force the robot rendered at the handle this step for the virtual wall and every
    /// fixture, N.
    pub haptic_force_world: Vector3<f64>,
    /// The tip estimate the wall (or the first fixture) is rendered at, m.
    pub tip_estimate_world: Option<Point3<f64>>,
    /// The true tip, m.
    pub tip_true_world: Point3<f64>,
    /// The fulcrum estimate of that rendering's lever, m.
    pub fulcrum_estimate_world: Option<Point3<f64>>,
    /// The true tip's penetration into the virtual wall, m (positive inside).
    pub wall_penetration_true: Option<f64>,
    /// The hand's phase this step.
    pub phase: HandPhase,
    /// Set on the step the hand let go.
    pub stop: Option<StopReason>,
}

/// Where a hand is in its task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum HandPhase {
    /// Moving the instrument about before the task (the estimators see motion).
    Warmup,
    /// Bringing the tip to the wall, instrument perpendicular.
    Approach,
    /// Holding the start pose in soft contact.
    Settle,
    /// Sliding over the wall: the measured part of the task.
    Slide,
    /// Driven from outside (a replay, a live stream).
    External,
    /// Let go: the run is over.
    Done,
}

impl HandPhase {
    /// Lower-case name, for CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Warmup => "warmup",
            Self::Approach => "approach",
            Self::Settle => "settle",
            Self::Slide => "slide",
            Self::External => "external",
            Self::Done => "done",
        }
    }
}

/// Why a hand let go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// The instrument is fully inserted: the task is complete.
    FullyInserted,
    /// The contact felt unsafe: the vibration measure reached `value` (threshold `threshold`).
    Unsafe {
        /// The measure, in the stop signal's unit.
        value: f64,
        /// Its threshold.
        threshold: f64,
    },
    /// A recorded hand ran out of samples.
    EndOfRecording,
    /// A live stream asked to let go.
    Released,
    /// A live stream went quiet for longer than allowed.
    Stale,
    /// A live hand's handle moved at `speed` m/s, faster than `limit` (`agent.max_handle_speed`):
    /// a device or a coupling out of control.
    TooFast {
        /// The handle's speed, m/s.
        speed: f64,
        /// The limit, m/s.
        limit: f64,
    },
}

impl StopReason {
    /// Short name, for CSV files and summaries.
    pub fn name(&self) -> &'static str {
        match self {
            Self::FullyInserted => "fully-inserted",
            Self::Unsafe { .. } => "unsafe",
            Self::EndOfRecording => "end-of-recording",
            Self::Released => "released",
            Self::Stale => "stale",
            Self::TooFast { .. } => "too-fast",
        }
    }
}

/// What the hand does in a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandAction {
    /// Force on the handle, world frame, N.
    pub force_world: Vector3<f64>,
    /// Task phase after this step's decision.
    pub phase: HandPhase,
    /// Set once, on the step the hand lets go (the force is then zero).
    pub stop: Option<StopReason>,
}

impl HandAction {
    /// Letting go for `reason`.
    pub fn release(reason: StopReason) -> Self {
        Self {
            force_world: Vector3::zeros(),
            phase: HandPhase::Done,
            stop: Some(reason),
        }
    }

    /// After letting go: no force, no new stop.
    pub fn idle() -> Self {
        Self {
            force_world: Vector3::zeros(),
            phase: HandPhase::Done,
            stop: None,
        }
    }
}

/// Whether and why a hand has let go: the stop is reported on the step it happens, and every
/// later step is idle (the reason stays readable).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct StopLatch(Option<StopReason>);

impl StopLatch {
    /// Lets go for `reason` (the first reason is kept).
    pub(crate) fn stop(&mut self, reason: StopReason) -> HandAction {
        match self.0 {
            Some(_) => HandAction::idle(),
            None => {
                self.0 = Some(reason);
                HandAction::release(reason)
            }
        }
    }

    /// Why the hand let go, if it has.
    pub(crate) fn reason(&self) -> Option<StopReason> {
        self.0
    }
}

/// A device a hand is driven by (a live hand's socket and the person at its other end): the
/// capability a [`HandAgent`] may have ([`HandAgent::device`]).
pub trait Device {
    /// What the stream delivered and dropped.
    fn stats(&self) -> LiveStats;

    /// The last step of the passivity observer on its coupling.
    fn coupling(&self) -> live::CouplingStep;

    /// Does the device want [`Device::feedback`] after each step?
    fn wants_feedback(&self) -> bool;

    /// The world after the step the hand acted in (called only when it wants it).
    fn feedback(&mut self, state: &HandFeedback);

    /// Before the run's first step: is it still waiting for someone to take the handle (a live
    /// hand before its first command, within `wait_first`)? Polled by [`crate::run::Runner`] so
    /// a trial's time starts when its person does.
    fn waiting(&mut self) -> bool;

    /// The address it listens on (after binding: a port 0 is resolved).
    fn local_addr(&self) -> Option<std::net::SocketAddr>;
}

/// A comanipulating hand.
pub trait HandAgent: Send {
    /// The force on the handle for the step starting at `p.t`. Called once per control step.
    fn act(&mut self, p: &Perception) -> HandAction;

    /// Where the hand would like the handle to be, if it has such a target (for recordings).
    fn target_world(&self) -> Option<Point3<f64>> {
        None
    }

    /// The device behind the hand, if it has one (a live hand's socket): what the loop asks of
    /// it besides acting. A hand without one (scripted, replayed, written in Python) has
    /// nothing more to do.
    fn device(&self) -> Option<&dyn Device> {
        None
    }

    /// [`HandAgent::device`], to wait on it and answer it.
    fn device_mut(&mut self) -> Option<&mut dyn Device> {
        None
    }

    /// Is the hand's task over before the step starting at `t` s (a recording of a run that was
    /// cut short ends there: [`crate::run::Runner`] stops without that step)?
    fn finished_before(&self, _t: f64) -> bool {
        false
    }
}

/// An impedance pulling the handle towards a target: `K (x* − x) + D (v* − v)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impedance {
    /// N/m.
    pub stiffness: f64,
    /// N·s/m.
    pub damping: f64,
}

impl Impedance {
    /// The force towards `target` (moving at `target_velocity`) for a handle at `x` moving at
    /// `v`.
    pub fn force(
        &self,
        target: &Point3<f64>,
        target_velocity: &Vector3<f64>,
        x: &Point3<f64>,
        v: &Vector3<f64>,
    ) -> Vector3<f64> {
        (target - x) * self.stiffness + (target_velocity - v) * self.damping
    }
}
