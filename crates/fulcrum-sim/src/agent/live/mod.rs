//! A live hand: commands streamed over UDP (127.0.0.1 by default) by a haptic device, a
//! teleoperation bridge or a script, and the world's state streamed back to it on the same socket.
//!
//! The folder's parts: `protocol.rs` (the wire format, pure), `session.rs` (the sequence and peer
//! rules, pure: [`Session`]), `transport.rs` (the UDP socket behind [`Link`]), `section.rs` (the scene
//! section, [`LiveSection`]), and here the hand: the
//! coupling, the staleness and the answers.
//!
//! # Commands
//!
//! One message per datagram, world frame, SI units. Text (ASCII, fields separated by spaces):
//!
//! ```text
//! <seq> force <fx> <fy> <fz>                 force on the handle, N (a force sensor on a real handle)
//! <seq> target <x> <y> <z>                   handle target, m, pulled by the hand's impedance
//! <seq> position <x> <y> <z> [<vx> <vy> <vz>] a haptic device's handle, m (m/s): the virtual coupling
//! <seq> release                              let go: the run ends
//! ```
//!
//! or binary (little-endian; byte 0 the protocol version, [`PROTOCOL_VERSION`]):
//!
//! ```text
//! u8 version | u8 kind (1 force, 2 target, 3 position, 4 release) | u64 seq | f64 x, y, z | [f64 vx, vy, vz]
//! ```
//!
//! 10 bytes for a release, 34 for a force, a target or a position, 58 for a position with its
//! velocity; any other length, kind or version is malformed.
//!
//! A `position` is coupled to the robot's handle by a spring–damper (`coupling_stiffness`,
//! `coupling_damping`; the standard virtual coupling that keeps a haptic loop passive): the
//! handle is pulled with `F = k (x_d − x) + b (v_d − v)` (`v_d = 0` when the device sends no
//! velocity: the damper then holds the handle to the ground, which only dissipates), and the
//! device is to render `−F`. The device is not trusted: a velocity it sends is used only where
//! it agrees with the velocity its positions show (within [`VELOCITY_TOLERANCE_M_S`] plus
//! [`VELOCITY_TOLERANCE_REL`] of it; else `v_d = 0`, counted as `implausible_velocity`), so a
//! wrong velocity cannot turn the damper into a source of energy; and a handle faster than
//! `agent.max_handle_speed` lets go (stop `too-fast`), as a person would.
//!
//! `seq` is an unsigned integer that must grow from message to message. A message that does not
//! parse, is longer than [`MAX_MESSAGE_BYTES`], carries a non-finite number or a coordinate
//! larger than [`MAX_POSITION_M`], or whose `seq` is
//! not above the last accepted one is dropped and counted ([`LiveStats`]). Sequence rules: `0`
//! restarts the sequence (a sender that restarted); a `seq` more than [`MAX_SEQ_JUMP`] above the
//! last accepted one is dropped as out of order; [`RESYNC_AFTER`] out-of-order datagrams in a
//! row from the peer (none accepted between) resynchronise: the last of them starts the
//! sequence afresh, counted (`resyncs`; one corrupt `18446744073709551615` accepted first, or a
//! sender restarted with a lower count, would otherwise lock out every later message); the seqs
//! skipped between two accepted messages are counted as lost (datagrams the network or the
//! kernel dropped). The rules are [`Session`]'s, pure and fuzzed. A force (or the impedance's
//! pull towards a target) larger than `max_force` is clamped to it and counted. The newest accepted command holds until the next. If no
//! message is accepted for `stale_after` (wall-clock time; `wait_first` for the first one), the
//! hand lets go and the run ends cleanly.
//!
//! The first peer a message is accepted from has the handle: datagrams from any other address
//! are ignored and counted (`foreign`). At most [`MAX_READS_PER_STEP`] datagrams are read a step
//! (a flood waits in the socket's buffer, and the kernel drops what overflows it).
//!
//! # State
//!
//! After every step (every `reply_every` steps; 0: never) the world answers the peer in the form
//! its last command came in:
//!
//! ```text
//! <seq> state <t> <handle x y z> <handle velocity x y z> <force x y z> <tip estimate x y z>
//!       <true tip x y z> <fulcrum estimate x y z> <wall penetration> <phase> <stop>
//! ```
//!
//! `seq` the last accepted command's, `force` what the device must display (N: `−F` of the
//! coupling for a position, else the force the robot renders at the handle for the virtual wall
//! and the fixtures), the estimates those the wall (or the first fixture) is rendered at,
//! `nan` before they exist, `phase` and `stop` words (`-`: none). Binary: the same fields as
//! `u8 version | u8 kind (128) | u64 seq | f64 t | 18 × f64 | f64 penetration | u8 phase | u8 stop`,
//! [`STATE_BYTES`] bytes (phase: 0 warmup … 5 done as [`HandPhase`] is ordered; stop: 0 none,
//! 1 fully inserted, 2 unsafe, 3 end of recording, 4 released, 5 stale, 6 too fast).
//!
//! ```text
//! echo "1 force 0 0 -1.5" | nc -u -w0 127.0.0.1 7070
//! ```

mod passivity;
mod protocol;
mod section;
mod session;
mod stats;
mod transport;

pub use passivity::{CouplingStep, MAX_PASSIVITY_DAMPING, Passivity, PassivityStats};
pub use protocol::{
    KIND_STATE, MAX_MESSAGE_BYTES, MAX_POSITION_M, PROTOCOL_VERSION, STATE_BYTES, STATE_FIELDS,
    StateMessage, parse_datagram,
};
pub use section::LiveSection;
pub use session::{MAX_SEQ_JUMP, RESYNC_AFTER, Session};
pub use stats::LiveStats;
pub use transport::{Link, UdpLink};

use super::{
    Device, HandAction, HandAgent, HandFeedback, HandPhase, Impedance, Perception, StopLatch,
    StopReason, UnsafeWatch,
};
use crate::histogram::Histogram;
use nalgebra::{Point3, Vector3};
use protocol::{Command, Wire};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// Default largest force a live hand applies, N (a firm push on a laparoscopic handle is
/// tens of newtons).
pub const DEFAULT_MAX_FORCE: f64 = 200.0;

/// Default fastest handle a live hand keeps hold of, m/s: a surgeon's hand moves an instrument at
/// centimetres to decimetres a second; a handle at metres a second is a device or a coupling out
/// of control, and the hand lets go as unsafe.
pub const DEFAULT_MAX_HANDLE_SPEED: f64 = 1.0;

/// The most datagrams read in one step.
pub const MAX_READS_PER_STEP: usize = 64;

/// A device's velocity is believed when within this of the velocity its positions show, m/s
/// (plus [`VELOCITY_TOLERANCE_REL`] of that velocity: arrival jitter makes the positions'
/// velocity rough, and a wrong one by a factor of several is what this guards against).
pub const VELOCITY_TOLERANCE_M_S: f64 = 0.1;

/// The relative part of the device velocity's tolerance (see [`VELOCITY_TOLERANCE_M_S`]).
pub const VELOCITY_TOLERANCE_REL: f64 = 1.0;

/// Two positions closer in arrival than this (s) give no velocity (a batch of datagrams read
/// at once): the last estimate stands.
const VELOCITY_MIN_INTERVAL_S: f64 = 2e-4;

/// Two positions farther apart in arrival than this (s) give no velocity either: the estimate is
/// forgotten (the device paused).
const VELOCITY_MAX_INTERVAL_S: f64 = 0.1;

/// A hand driven by datagrams (UDP in the world: [`UdpLink`]).
#[derive(Debug)]
pub struct LiveHand {
    link: Box<dyn Link>,
    session: Session,
    impedance: Impedance,
    coupling: Impedance,
    stale_after: Duration,
    wait_first: Duration,
    started: Option<Instant>,
    /// The velocity the device's positions show, m/s, from the last two accepted positions.
    positions_velocity: Option<Vector3<f64>>,
    /// The last accepted position and when it arrived.
    last_position: Option<(Point3<f64>, Instant)>,
    /// The command acting, its device velocity dropped where implausible.
    command: Command,
    max_handle_speed: f64,
    reply_every: u64,
    steps: u64,
    /// A command accepted since the last step.
    fresh: bool,
    /// The force the device is to display (the coupling's reaction for a position).
    device_force: Option<Vector3<f64>>,
    /// The text state message, kept from step to step (no allocation in the loop).
    text: String,
    /// Command ages at the steps that used them, s (10 µs bins up to 1 s).
    ages: Histogram,
    stats: LiveStats,
    stopped: StopLatch,
    max_force: f64,
    /// The command acting now had its force clamped (counted once).
    clamped_now: bool,
    /// The unsafe-contact stop, judged from the first step the robot renders a force at the
    /// handle ([`LiveHand::with_unsafe_stop`]).
    watch: Option<UnsafeWatch>,
    /// When the robot first rendered a force at the handle, s of simulated time.
    contact_since: Option<f64>,
    /// The passivity observer (and controller) on the coupling of `position` commands.
    passivity: Passivity,
}

impl LiveHand {
    /// Listens on `address` over UDP; `target` messages are pulled by `impedance`, `position`
    /// messages by the default coupling (see [`LiveHand::with_coupling`]).
    pub fn bind(
        address: SocketAddr,
        impedance: Impedance,
        stale_after: Duration,
        wait_first: Duration,
    ) -> std::io::Result<Self> {
        Ok(Self::over(
            Box::new(UdpLink::bind(address)?),
            impedance,
            stale_after,
            wait_first,
        ))
    }

    /// The hand over any datagram link (an in-process one in tests), with [`LiveHand::bind`]'s
    /// defaults.
    pub fn over(
        link: Box<dyn Link>,
        impedance: Impedance,
        stale_after: Duration,
        wait_first: Duration,
    ) -> Self {
        Self {
            link,
            session: Session::new(stale_after / 2),
            impedance,
            coupling: DEFAULT_COUPLING,
            stale_after,
            wait_first,
            started: None,
            positions_velocity: None,
            last_position: None,
            command: Command::Idle,
            max_handle_speed: DEFAULT_MAX_HANDLE_SPEED,
            reply_every: 1,
            steps: 0,
            fresh: false,
            device_force: None,
            text: String::with_capacity(MAX_MESSAGE_BYTES * 2),
            ages: Histogram::new(1e-5, 100_000),
            stats: LiveStats::default(),
            stopped: StopLatch::default(),
            max_force: DEFAULT_MAX_FORCE,
            clamped_now: false,
            watch: None,
            contact_since: None,
            passivity: Passivity::new(1e-3, false),
        }
    }

    /// Observes the coupling's energy at control period `period` s (default 1 ms; the scene's
    /// `dt`), and with `controller` adds the damping that keeps it passive (see
    /// [`Passivity`]).
    pub fn with_passivity(mut self, period: f64, controller: bool) -> Self {
        self.passivity = Passivity::new(period, controller);
        self
    }

    /// Clamps every force to `max_force` N (default: [`DEFAULT_MAX_FORCE`]).
    pub fn with_max_force(mut self, max_force: f64) -> Self {
        self.max_force = max_force;
        self
    }

    /// The virtual coupling of `position` messages (default: [`DEFAULT_COUPLING`]).
    pub fn with_coupling(mut self, coupling: Impedance) -> Self {
        self.coupling = coupling;
        self
    }

    /// Lets go (stop `too-fast`) when the handle moves faster than `speed` m/s (default:
    /// [`DEFAULT_MAX_HANDLE_SPEED`]).
    pub fn with_max_handle_speed(mut self, speed: f64) -> Self {
        self.max_handle_speed = speed;
        self
    }

    /// Answers with a state message every `every` steps (default 1; 0: never).
    pub fn with_reply_every(mut self, every: u64) -> Self {
        self.reply_every = every;
        self
    }

    /// Lets go as unsafe (as the scripted subject does) when `watch` finds the contact unsafe,
    /// its grace time counted from the first step the robot renders a force at the handle.
    pub fn with_unsafe_stop(mut self, watch: UnsafeWatch) -> Self {
        self.watch = Some(watch);
        self
    }

    /// The address listened on (useful after binding port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.link.local_addr()
    }

    /// A peer silent this long (half of `stale_after`) gives the handle to the next peer that
    /// sends a valid command: a device program restarted on a new port takes over before the
    /// run goes stale, while two peers sending at once never do.
    pub fn handover_after(&self) -> Duration {
        self.session.handover_after()
    }

    /// What the stream delivered so far.
    pub fn stats(&self) -> LiveStats {
        LiveStats {
            command_age_s: self.ages.summary(),
            passivity: self.passivity.stats(),
            ..self.stats
        }
    }

    fn drain(&mut self) {
        // Larger than any valid message, so an over-long datagram is seen as such (the kernel
        // truncates it to the buffer) instead of its prefix being parsed.
        let mut buf = [0u8; 4 * MAX_MESSAGE_BYTES];
        for _ in 0..MAX_READS_PER_STEP {
            match self.link.receive(&mut buf) {
                Ok(Some((n, from, arrived))) => {
                    if self
                        .session
                        .offer(&mut self.stats, from, arrived, &buf[..n])
                    {
                        self.accept(arrived);
                    }
                }
                Ok(None) => break,
                // Anything else (e.g. an ICMP error reported on the socket): count it and stop
                // reading for this step, so a persistent error cannot spin the loop.
                Err(_) => {
                    self.stats.received += 1;
                    self.stats.malformed += 1;
                    break;
                }
            }
        }
    }

    /// The session accepted a command that arrived at `arrived`: it acts from now on, a device
    /// velocity only where its positions bear it out.
    fn accept(&mut self, arrived: Instant) {
        self.clamped_now = false;
        self.fresh = true;
        self.command = match self.session.command() {
            Command::Position(x, v) => {
                if let Some((x0, t0)) = self.last_position {
                    let dt = arrived.saturating_duration_since(t0).as_secs_f64();
                    if dt > VELOCITY_MAX_INTERVAL_S {
                        self.positions_velocity = None;
                    } else if dt >= VELOCITY_MIN_INTERVAL_S {
                        self.positions_velocity = Some((x - x0) / dt);
                    }
                }
                self.last_position = Some((x, arrived));
                let shown = self.positions_velocity.unwrap_or_else(Vector3::zeros);
                let believed = v.filter(|v| {
                    (v - shown).norm()
                        <= VELOCITY_TOLERANCE_M_S + VELOCITY_TOLERANCE_REL * shown.norm()
                });
                if v.is_some() && believed.is_none() {
                    self.stats.implausible_velocity += 1;
                }
                Command::Position(x, believed)
            }
            other => {
                self.last_position = None;
                self.positions_velocity = None;
                other
            }
        };
    }

    /// `force` limited to `max_force`, the clamp counted once per command.
    fn clamp(&mut self, force: Vector3<f64>) -> Vector3<f64> {
        match scaled_to(force, self.max_force) {
            Some(f) => {
                if !self.clamped_now {
                    self.stats.clamped += 1;
                    self.clamped_now = true;
                }
                f
            }
            None => force,
        }
    }

    /// Why the hand must stop now, if it must: the stream went stale (or never began), the
    /// contact felt unsafe (with `unsafe_stop`: this step's perception is fed to the watch, and
    /// the contact's start recorded), or the handle moved faster than allowed.
    fn safety_stop(
        &mut self,
        p: &Perception,
        now: Instant,
        started: Instant,
    ) -> Option<StopReason> {
        let stale = match self.session.last_accepted() {
            Some(t) => now.duration_since(t) > self.stale_after,
            None => now.duration_since(started) > self.wait_first,
        };
        if stale {
            return Some(StopReason::Stale);
        }
        if let Some(watch) = self.watch.as_mut() {
            if self.contact_since.is_none() && p.haptic_force_world != Vector3::zeros() {
                self.contact_since = Some(p.t);
            }
            if let Some(reason) = watch.push(p, self.contact_since.map(|t0| p.t - t0)) {
                return Some(reason);
            }
        }
        let speed = p.handle_velocity_world.norm();
        if !(speed <= self.max_handle_speed) {
            return Some(StopReason::TooFast {
                speed,
                limit: self.max_handle_speed,
            });
        }
        None
    }

    /// A position command's force on the handle (the virtual coupling, clamped) and the force
    /// the device displays (with the passivity controller's damping, where it acts).
    fn position_force(
        &mut self,
        x: &Point3<f64>,
        v: Option<Vector3<f64>>,
        p: &Perception,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let f = self.coupling.force(
            x,
            &v.unwrap_or_else(Vector3::zeros),
            &p.handle_world,
            &p.handle_velocity_world,
        );
        let f = self.clamp(f);
        // The device's velocity as believed, else as its positions show it.
        let v = v.or(self.positions_velocity).unwrap_or_else(Vector3::zeros);
        let display = match self.passivity.step(&f, &v) {
            Some(damping) => {
                // What the display's force limit leaves of it is what is booked.
                let wanted = -f + damping;
                let shown = scaled_to(wanted, self.max_force).unwrap_or(wanted);
                self.passivity.displayed(&(shown + f), &v);
                shown
            }
            None => -f,
        };
        (f, display)
    }
}

/// `force` scaled down to `max` N in magnitude if it is larger (`None`: it is not). Scaled by
/// the largest component first: |(1e308, 0, 0)| squared would overflow.
fn scaled_to(force: Vector3<f64>, max: f64) -> Option<Vector3<f64>> {
    let scale = force.amax();
    (scale > 0.0 && scale * (force / scale).norm() > max).then(|| {
        let unit = force / scale;
        unit * (max / unit.norm())
    })
}

/// The default virtual coupling of a `position` stream: 1000 N/m and 10 N·s/m (passive at 1 kHz
/// for any damping above `k T / 2` = 0.5 N·s/m).
pub const DEFAULT_COUPLING: Impedance = Impedance {
    stiffness: 1000.0,
    damping: 10.0,
};

impl HandAgent for LiveHand {
    fn act(&mut self, p: &Perception) -> HandAction {
        // No power flows through the coupling on a step it does not act (a stop, another
        // command); a position command's step books its own.
        self.passivity.idle();
        if self.stopped.reason().is_some() {
            return HandAction::idle();
        }
        let now = Instant::now();
        let started = *self.started.get_or_insert(now);
        self.drain();
        if let Some(reason) = self.safety_stop(p, now, started) {
            self.device_force = None;
            return self.stopped.stop(reason);
        }
        if let Some(t) = self.session.last_accepted() {
            if !self.fresh && self.stats.accepted > 0 {
                self.stats.repeated += 1;
            }
            self.ages.push(now.duration_since(t).as_secs_f64());
        }
        self.fresh = false;
        let (force, device) = match self.command {
            Command::Idle => (Vector3::zeros(), None),
            Command::Force(f) => (self.clamp(f), None),
            Command::Target(x) => {
                let f = self.impedance.force(
                    &x,
                    &Vector3::zeros(),
                    &p.handle_world,
                    &p.handle_velocity_world,
                );
                (self.clamp(f), None)
            }
            Command::Position(x, v) => {
                let (f, display) = self.position_force(&x, v, p);
                (f, Some(display))
            }
            Command::Release => {
                self.device_force = None;
                return self.stopped.stop(StopReason::Released);
            }
        };
        self.device_force = device;
        HandAction {
            force_world: force,
            phase: HandPhase::External,
            stop: None,
        }
    }

    fn target_world(&self) -> Option<Point3<f64>> {
        match self.command {
            Command::Target(x) | Command::Position(x, _) => Some(x),
            _ => None,
        }
    }

    fn device(&self) -> Option<&dyn Device> {
        Some(self)
    }

    fn device_mut(&mut self) -> Option<&mut dyn Device> {
        Some(self)
    }
}

impl Device for LiveHand {
    fn stats(&self) -> LiveStats {
        LiveHand::stats(self)
    }

    fn coupling(&self) -> CouplingStep {
        self.passivity.last()
    }

    fn waiting(&mut self) -> bool {
        if self.stopped.reason().is_some() {
            return false;
        }
        let now = Instant::now();
        let started = *self.started.get_or_insert(now);
        self.drain();
        self.session.last_accepted().is_none() && now.duration_since(started) <= self.wait_first
    }

    fn local_addr(&self) -> Option<SocketAddr> {
        LiveHand::local_addr(self).ok()
    }

    fn wants_feedback(&self) -> bool {
        self.reply_every > 0
    }

    fn feedback(&mut self, f: &HandFeedback) {
        self.steps += 1;
        let Some((peer, wire)) = self.session.peer() else {
            return;
        };
        if self.reply_every == 0 || !self.steps.is_multiple_of(self.reply_every) {
            return;
        }
        let message = StateMessage {
            seq: self.session.last_seq(),
            feedback: *f,
            force_world: self.device_force.unwrap_or(f.haptic_force_world),
        };
        let sent = match wire {
            Wire::Text => {
                message.write_text(&mut self.text);
                self.link.send_to(self.text.as_bytes(), peer)
            }
            Wire::Binary => self.link.send_to(&message.binary(), peer),
        };
        match sent {
            Ok(_) => self.stats.replies += 1,
            Err(_) => self.stats.reply_errors += 1,
        }
    }
}
