//! A live hand: commands streamed over UDP (127.0.0.1 by default) by a haptic device, a
//! teleoperation bridge or a script, and the world's state streamed back to it on the same socket.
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
//! device is to render `−F`.
//!
//! `seq` is an unsigned integer that must grow from message to message. A message that does not
//! parse, is longer than [`MAX_MESSAGE_BYTES`], carries a non-finite number or a coordinate
//! larger than [`MAX_POSITION_M`], or whose `seq` is
//! not above the last accepted one is dropped and counted ([`LiveStats`]). Sequence rules: `0`
//! restarts the sequence (a sender that restarted); a `seq` more than [`MAX_SEQ_JUMP`] above the
//! last accepted one is dropped as out of order (one corrupt `18446744073709551615` would
//! otherwise lock out every later message); the seqs skipped between two accepted messages are
//! counted as lost (datagrams the network or the kernel dropped). A force (or the impedance's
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
//! 1 fully inserted, 2 unsafe, 3 end of recording, 4 released, 5 stale).
//!
//! ```text
//! echo "1 force 0 0 -1.5" | nc -u -w0 127.0.0.1 7070
//! ```

use super::{
    HandAction, HandAgent, HandFeedback, HandPhase, Impedance, Perception, StopLatch, StopReason,
    UnsafeWatch,
};
use crate::histogram::Histogram;
use nalgebra::{Point3, Vector3};
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// Counts of what the stream delivered.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LiveStats {
    /// Datagrams received.
    pub received: u64,
    /// Accepted commands.
    pub accepted: u64,
    /// Dropped: not a message of the format (a binary frame of a wrong length, kind or version
    /// too).
    pub malformed: u64,
    /// Dropped: a NaN or infinite number, or a position beyond [`MAX_POSITION_M`].
    pub non_finite: u64,
    /// Dropped: `seq` not above the last accepted one, or implausibly far above it.
    pub out_of_order: u64,
    /// Messages never received: the gaps in `seq` between accepted messages.
    pub lost: u64,
    /// Commands whose force was clamped to `max_force` (once per command, however many steps
    /// it acted).
    pub clamped: u64,
    /// Ignored: datagrams from an address other than the peer that has the handle.
    pub foreign: u64,
    /// Times a new peer took the handle from one silent for [`LiveHand::handover_after`] (a
    /// device program restarted on another port).
    pub handovers: u64,
    /// State datagrams sent back to the peer.
    pub replies: u64,
    /// State datagrams the socket refused to send.
    pub reply_errors: u64,
    /// Steps that acted on a command (after the first) with no newer one accepted since the
    /// last step.
    pub repeated: u64,
    /// Steps that acted on a command: their command's age (from its arrival to the step) p50,
    /// p99 and largest, s.
    pub command_age_s: [f64; 3],
}

/// The longest valid message, bytes (`18446744073709551615 position` and six numbers in full
/// precision fit in about 160): a longer datagram is malformed, never a truncated prefix.
pub const MAX_MESSAGE_BYTES: usize = 256;

/// The largest step up in `seq` that is believed (a million messages lost in a row is no stream).
pub const MAX_SEQ_JUMP: u64 = 1_000_000;

/// Default largest force a live hand applies, N (a firm push on a laparoscopic handle is
/// tens of newtons).
pub const DEFAULT_MAX_FORCE: f64 = 200.0;

/// The binary protocol's version (byte 0 of every frame).
pub const PROTOCOL_VERSION: u8 = 1;

/// The largest coordinate of a streamed position or target, m (and of a velocity, m/s): a
/// robot's workspace is a metre; 1e300 m is a corrupt number, not a command.
pub const MAX_POSITION_M: f64 = 100.0;

/// The most datagrams read in one step.
pub const MAX_READS_PER_STEP: usize = 64;

/// A binary state frame's length, bytes.
pub const STATE_BYTES: usize = 2 + 8 + 8 + 18 * 8 + 8 + 2;

const KIND_FORCE: u8 = 1;
const KIND_TARGET: u8 = 2;
const KIND_POSITION: u8 = 3;
const KIND_RELEASE: u8 = 4;
/// The kind byte of a state frame.
pub const KIND_STATE: u8 = 128;

impl LiveStats {
    /// Every dropped message.
    pub fn dropped(&self) -> u64 {
        self.malformed + self.non_finite + self.out_of_order
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Command {
    Idle,
    Force(Vector3<f64>),
    Target(Point3<f64>),
    Position(Point3<f64>, Option<Vector3<f64>>),
    Release,
}

/// The form a peer speaks in (and is answered in).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wire {
    Text,
    Binary,
}

enum Parsed {
    Ok(u64, Command),
    Malformed,
    NonFinite,
}

/// Parses one datagram the way the live hand does (for tests and the fuzzer): `Some(seq)` for a
/// valid message, `None` for a malformed, over-long or non-finite one. Never panics.
pub fn parse_datagram(bytes: &[u8]) -> Option<u64> {
    match parse_any(bytes).0 {
        Parsed::Ok(seq, _) => Some(seq),
        _ => None,
    }
}

fn parse_any(bytes: &[u8]) -> (Parsed, Wire) {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return (Parsed::Malformed, Wire::Text);
    }
    // A text message starts with its seq's first digit (or white space); a frame with its
    // version, a byte no text message starts with.
    match bytes.first() {
        Some(b) if *b < 0x09 => (parse_binary(bytes), Wire::Binary),
        _ => (
            std::str::from_utf8(bytes).map_or(Parsed::Malformed, parse),
            Wire::Text,
        ),
    }
}

/// A command's vector: finite, and a coordinate of at most [`MAX_POSITION_M`] for a point.
fn checked(v: Vector3<f64>, point: bool) -> Result<Vector3<f64>, Parsed> {
    let bound = if point { MAX_POSITION_M } else { f64::INFINITY };
    if v.iter().all(|x| x.is_finite() && x.abs() <= bound) {
        Ok(v)
    } else {
        Err(Parsed::NonFinite)
    }
}

fn parse_binary(bytes: &[u8]) -> Parsed {
    let f64_at = |k: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[k..k + 8]);
        f64::from_le_bytes(b)
    };
    let vector_at = |k: usize| Vector3::new(f64_at(k), f64_at(k + 8), f64_at(k + 16));
    if bytes.len() < 10 || bytes[0] != PROTOCOL_VERSION {
        return Parsed::Malformed;
    }
    let mut seq = [0u8; 8];
    seq.copy_from_slice(&bytes[2..10]);
    let seq = u64::from_le_bytes(seq);
    let command = match (bytes[1], bytes.len()) {
        (KIND_RELEASE, 10) => Ok(Command::Release),
        (KIND_FORCE, 34) => checked(vector_at(10), false).map(Command::Force),
        (KIND_TARGET, 34) => checked(vector_at(10), true).map(|v| Command::Target(v.into())),
        (KIND_POSITION, 34) => {
            checked(vector_at(10), true).map(|v| Command::Position(v.into(), None))
        }
        (KIND_POSITION, 58) => checked(vector_at(10), true).and_then(|x| {
            checked(vector_at(34), true).map(|v| Command::Position(x.into(), Some(v)))
        }),
        _ => Err(Parsed::Malformed),
    };
    match command {
        Ok(c) => Parsed::Ok(seq, c),
        Err(p) => p,
    }
}

fn parse(text: &str) -> Parsed {
    let mut it = text.split_whitespace();
    let Some(Ok(seq)) = it.next().map(str::parse::<u64>) else {
        return Parsed::Malformed;
    };
    let kind = it.next();
    let nums: Vec<&str> = it.collect();
    let vector = |nums: &[&str], point: bool| -> Result<Vector3<f64>, Parsed> {
        if nums.len() != 3 {
            return Err(Parsed::Malformed);
        }
        let mut v = Vector3::zeros();
        for (slot, s) in v.iter_mut().zip(nums) {
            *slot = s.parse::<f64>().map_err(|_| Parsed::Malformed)?;
        }
        checked(v, point)
    };
    let command = match kind {
        Some("force") => vector(&nums, false).map(Command::Force),
        Some("target") => vector(&nums, true).map(|v| Command::Target(Point3::from(v))),
        Some("position") if nums.len() == 3 => {
            vector(&nums, true).map(|v| Command::Position(v.into(), None))
        }
        Some("position") if nums.len() == 6 => vector(&nums[..3], true)
            .and_then(|x| vector(&nums[3..], true).map(|v| Command::Position(x.into(), Some(v)))),
        Some("release") if nums.is_empty() => Ok(Command::Release),
        _ => Err(Parsed::Malformed),
    };
    match command {
        Ok(c) => Parsed::Ok(seq, c),
        Err(p) => p,
    }
}

/// A state message, as the world sends it (text or binary, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateMessage {
    /// The last accepted command's seq.
    pub seq: u64,
    /// The world after the step.
    pub feedback: HandFeedback,
    /// What the device must display, N.
    pub force_world: Vector3<f64>,
}

fn phase_code(p: HandPhase) -> u8 {
    p as u8
}

fn stop_code(s: Option<StopReason>) -> u8 {
    match s {
        None => 0,
        Some(StopReason::FullyInserted) => 1,
        Some(StopReason::Unsafe { .. }) => 2,
        Some(StopReason::EndOfRecording) => 3,
        Some(StopReason::Released) => 4,
        Some(StopReason::Stale) => 5,
    }
}

impl StateMessage {
    /// The numbers after `seq` and `t`, in the message's order (NaN for what does not exist).
    fn numbers(&self) -> [f64; 19] {
        let f = &self.feedback;
        let nan = Vector3::repeat(f64::NAN);
        let p = |o: Option<Point3<f64>>| o.map_or(nan, |p| p.coords);
        let parts = [
            f.handle_world.coords,
            f.handle_velocity_world,
            self.force_world,
            p(f.tip_estimate_world),
            f.tip_true_world.coords,
            p(f.fulcrum_estimate_world),
        ];
        let mut out = [f64::NAN; 19];
        for (k, v) in parts.iter().enumerate() {
            out[3 * k..3 * k + 3].copy_from_slice(v.as_slice());
        }
        out[18] = f.wall_penetration_true.unwrap_or(f64::NAN);
        out
    }

    /// The text form.
    pub fn text(&self) -> String {
        let mut s = String::new();
        self.write_text(&mut s);
        s
    }

    /// The text form into `s` (cleared first: a buffer kept from step to step allocates once).
    pub fn write_text(&self, s: &mut String) {
        use std::fmt::Write as _;
        s.clear();
        let _ = write!(s, "{} state ", self.seq);
        write_number(s, self.feedback.t);
        for v in self.numbers() {
            s.push(' ');
            write_number(s, v);
        }
        let _ = write!(
            s,
            " {} {}",
            self.feedback.phase.name(),
            self.feedback.stop.map_or("-", |r| r.name())
        );
    }

    /// The binary form ([`STATE_BYTES`] bytes).
    pub fn binary(&self) -> [u8; STATE_BYTES] {
        let mut b = [0u8; STATE_BYTES];
        b[0] = PROTOCOL_VERSION;
        b[1] = KIND_STATE;
        b[2..10].copy_from_slice(&self.seq.to_le_bytes());
        b[10..18].copy_from_slice(&self.feedback.t.to_le_bytes());
        for (k, v) in self.numbers().iter().enumerate() {
            b[18 + 8 * k..26 + 8 * k].copy_from_slice(&v.to_le_bytes());
        }
        b[STATE_BYTES - 2] = phase_code(self.feedback.phase);
        b[STATE_BYTES - 1] = stop_code(self.feedback.stop);
        b
    }
}

/// One datagram from `socket` into `buf`: its length, its sender, and when it arrived — the
/// kernel's stamp (`SO_TIMESTAMP`) brought onto the monotonic clock, so a command's age counts
/// the time it waited in the socket; the read time where there is no stamp.
fn receive(socket: &UdpSocket, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr, Instant)> {
    #[cfg(unix)]
    {
        use nix::sys::socket::{
            ControlMessageOwned, MsgFlags, SockaddrLike as _, SockaddrStorage, recvmsg,
        };
        use std::os::fd::AsRawFd as _;
        // Room for one `timeval` control message, on the stack (no allocation in the loop).
        let mut space = [0u8; 64];
        let mut iov = [std::io::IoSliceMut::new(buf)];
        let r = recvmsg::<SockaddrStorage>(
            socket.as_raw_fd(),
            &mut iov,
            Some(&mut space),
            MsgFlags::empty(),
        )
        .map_err(std::io::Error::from)?;
        let from = r.address.as_ref().and_then(|a| {
            a.as_sockaddr_in()
                .map(|v4| SocketAddr::from(*v4))
                .or_else(|| a.as_sockaddr_in6().map(|v6| SocketAddr::from(*v6)))
        });
        let Some(from) = from else {
            return Err(std::io::Error::other(format!(
                "a datagram from an address of family {:?}",
                r.address.and_then(|a| a.family())
            )));
        };
        let now = Instant::now();
        let stamped = r.cmsgs().ok().and_then(|mut c| {
            c.find_map(|m| match m {
                ControlMessageOwned::ScmTimestamp(tv) => Some(tv),
                _ => None,
            })
        });
        let arrived = stamped.map_or(now, |tv| {
            let at = std::time::UNIX_EPOCH
                + Duration::new(
                    tv.tv_sec().max(0) as u64,
                    (tv.tv_usec().clamp(0, 999_999) * 1000) as u32,
                );
            // Waited since: never negative, never before the epoch of the monotonic clock (a
            // wall clock stepped back or forward by NTP bounds the error to the step).
            let waited = std::time::SystemTime::now()
                .duration_since(at)
                .unwrap_or(Duration::ZERO);
            now.checked_sub(waited).unwrap_or(now)
        });
        Ok((r.bytes, from, arrived))
    }
    #[cfg(not(unix))]
    {
        let (n, from) = socket.recv_from(buf)?;
        Ok((n, from, Instant::now()))
    }
}

/// `v` in the fewest characters that read back to it exactly: plain decimals from 1e-4 to 1e15,
/// exponent form beyond (`1e-20`, not twenty zeros).
fn write_number(s: &mut String, v: f64) {
    use std::fmt::Write as _;
    let a = v.abs();
    let _ = if a == 0.0 || !a.is_finite() || (1e-4..1e15).contains(&a) {
        write!(s, "{v}")
    } else {
        write!(s, "{v:e}")
    };
}

/// A hand driven by UDP messages.
#[derive(Debug)]
pub struct LiveHand {
    socket: UdpSocket,
    impedance: Impedance,
    coupling: Impedance,
    stale_after: Duration,
    wait_first: Duration,
    started: Option<Instant>,
    last_accepted: Option<Instant>,
    last_seq: Option<u64>,
    command: Command,
    /// The peer that has the handle, and the form it speaks.
    peer: Option<(SocketAddr, Wire)>,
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
}

impl LiveHand {
    /// Listens on `address`; `target` messages are pulled by `impedance`, `position` messages
    /// by the default coupling (see [`LiveHand::with_coupling`]).
    pub fn bind(
        address: SocketAddr,
        impedance: Impedance,
        stale_after: Duration,
        wait_first: Duration,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(address)?;
        socket.set_nonblocking(true)?;
        // The kernel stamps each datagram's arrival (where it cannot, the read time stands in).
        #[cfg(unix)]
        let _ = nix::sys::socket::setsockopt(
            &socket,
            nix::sys::socket::sockopt::ReceiveTimestamp,
            &true,
        );
        Ok(Self {
            socket,
            impedance,
            coupling: DEFAULT_COUPLING,
            stale_after,
            wait_first,
            started: None,
            last_accepted: None,
            last_seq: None,
            command: Command::Idle,
            peer: None,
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
        })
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
        self.socket.local_addr()
    }

    /// A peer silent this long (half of `stale_after`) gives the handle to the next peer that
    /// sends a valid command: a device program restarted on a new port takes over before the
    /// run goes stale, while two peers sending at once never do.
    pub fn handover_after(&self) -> Duration {
        self.stale_after / 2
    }

    /// What the stream delivered so far.
    pub fn stats(&self) -> LiveStats {
        LiveStats {
            command_age_s: self.ages.summary(),
            ..self.stats
        }
    }

    fn drain(&mut self) {
        // Larger than any valid message, so an over-long datagram is seen as such (the kernel
        // truncates it to the buffer) instead of its prefix being parsed.
        let mut buf = [0u8; 4 * MAX_MESSAGE_BYTES];
        for _ in 0..MAX_READS_PER_STEP {
            match receive(&self.socket, &mut buf) {
                Ok((n, from, arrived)) => {
                    self.stats.received += 1;
                    let foreign = self.peer.is_some_and(|(p, _)| p != from);
                    let (parsed, wire) = if n > MAX_MESSAGE_BYTES {
                        (Parsed::Malformed, Wire::Text)
                    } else {
                        parse_any(&buf[..n])
                    };
                    if foreign {
                        let silent = self
                            .last_accepted
                            .is_none_or(|t| t.elapsed() >= self.handover_after());
                        if !(silent && matches!(parsed, Parsed::Ok(..))) {
                            self.stats.foreign += 1;
                            continue;
                        }
                        // The new peer's stream starts afresh.
                        self.stats.handovers += 1;
                        self.last_seq = None;
                    }
                    match parsed {
                        Parsed::Ok(seq, c) => {
                            let fresh = match self.last_seq {
                                None => true,
                                Some(_) if seq == 0 => true,
                                Some(last) => seq > last && seq - last <= MAX_SEQ_JUMP,
                            };
                            if fresh {
                                if let Some(last) = self.last_seq
                                    && seq > last
                                {
                                    self.stats.lost += seq - last - 1;
                                }
                                self.last_seq = Some(seq);
                                self.command = c;
                                self.clamped_now = false;
                                self.peer = Some((from, wire));
                                self.fresh = true;
                                self.stats.accepted += 1;
                                self.last_accepted = Some(arrived);
                            } else {
                                self.stats.out_of_order += 1;
                            }
                        }
                        Parsed::Malformed => self.stats.malformed += 1,
                        Parsed::NonFinite => self.stats.non_finite += 1,
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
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

    fn clamp(&mut self, force: Vector3<f64>) -> Vector3<f64> {
        // Scaled by the largest component first: |(1e308, 0, 0)| squared would overflow.
        let scale = force.amax();
        if scale > 0.0 && scale * (force / scale).norm() > self.max_force {
            if !self.clamped_now {
                self.stats.clamped += 1;
                self.clamped_now = true;
            }
            let unit = force / scale;
            unit * (self.max_force / unit.norm())
        } else {
            force
        }
    }
}

/// The default virtual coupling of a `position` stream: 1000 N/m and 10 N·s/m (passive at 1 kHz
/// for any damping above `k T / 2` = 0.5 N·s/m).
pub const DEFAULT_COUPLING: Impedance = Impedance {
    stiffness: 1000.0,
    damping: 10.0,
};

impl HandAgent for LiveHand {
    fn act(&mut self, p: &Perception) -> HandAction {
        if self.stopped.reason().is_some() {
            return HandAction::idle();
        }
        let now = Instant::now();
        let started = *self.started.get_or_insert(now);
        self.drain();
        let stale = match self.last_accepted {
            Some(t) => now.duration_since(t) > self.stale_after,
            None => now.duration_since(started) > self.wait_first,
        };
        if stale {
            self.device_force = None;
            return self.stopped.stop(StopReason::Stale);
        }
        if let Some(watch) = self.watch.as_mut() {
            if self.contact_since.is_none() && p.haptic_force_world != Vector3::zeros() {
                self.contact_since = Some(p.t);
            }
            if let Some(reason) = watch.push(p, self.contact_since.map(|t0| p.t - t0)) {
                self.device_force = None;
                return self.stopped.stop(reason);
            }
        }
        if let Some(t) = self.last_accepted {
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
                let f = self.coupling.force(
                    &x,
                    &v.unwrap_or_else(Vector3::zeros),
                    &p.handle_world,
                    &p.handle_velocity_world,
                );
                let f = self.clamp(f);
                (f, Some(-f))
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

    fn live_stats(&self) -> Option<LiveStats> {
        Some(self.stats())
    }

    fn waiting(&mut self) -> bool {
        if self.stopped.reason().is_some() {
            return false;
        }
        let now = Instant::now();
        let started = *self.started.get_or_insert(now);
        self.drain();
        self.last_accepted.is_none() && now.duration_since(started) <= self.wait_first
    }

    fn local_addr(&self) -> Option<SocketAddr> {
        LiveHand::local_addr(self).ok()
    }

    fn wants_feedback(&self) -> bool {
        self.reply_every > 0
    }

    fn feedback(&mut self, f: &HandFeedback) {
        self.steps += 1;
        let Some((peer, wire)) = self.peer else {
            return;
        };
        if self.reply_every == 0 || !self.steps.is_multiple_of(self.reply_every) {
            return;
        }
        let message = StateMessage {
            seq: self.last_seq.unwrap_or(0),
            feedback: *f,
            force_world: self.device_force.unwrap_or(f.haptic_force_world),
        };
        let sent = match wire {
            Wire::Text => {
                message.write_text(&mut self.text);
                self.socket.send_to(self.text.as_bytes(), peer)
            }
            Wire::Binary => self.socket.send_to(&message.binary(), peer),
        };
        match sent {
            Ok(_) => self.stats.replies += 1,
            Err(_) => self.stats.reply_errors += 1,
        }
    }
}
