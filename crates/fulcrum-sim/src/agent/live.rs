//! A live hand: commands streamed over UDP (127.0.0.1 by default) by a haptic device, a
//! teleoperation bridge or a script.
//!
//! # Message format
//!
//! One message per datagram, ASCII, fields separated by spaces, world frame, SI units:
//!
//! ```text
//! <seq> force <fx> <fy> <fz>     force on the handle, N
//! <seq> target <x> <y> <z>       handle target, m, pulled by the hand's impedance
//! <seq> release                  let go: the run ends
//! ```
//!
//! `seq` is an unsigned integer that must grow from message to message. A message that does not
//! parse, is longer than [`MAX_MESSAGE_BYTES`], carries a non-finite number, or whose `seq` is
//! not above the last accepted one is dropped and counted ([`LiveStats`]). Sequence rules: `0`
//! restarts the sequence (a sender that restarted); a `seq` more than [`MAX_SEQ_JUMP`] above the
//! last accepted one is dropped as out of order (one corrupt `18446744073709551615` would
//! otherwise lock out every later message); the seqs skipped between two accepted messages are
//! counted as lost (datagrams the network or the kernel dropped). A force (or the impedance's
//! pull towards a target) larger than `max_force` is clamped to it and counted. The newest accepted command holds until the next. If no
//! message is accepted for `stale_after` (wall-clock time; `wait_first` for the first one), the
//! hand lets go and the run ends cleanly.
//!
//! ```text
//! echo "1 force 0 0 -1.5" | nc -u -w0 127.0.0.1 7070
//! ```

use super::{HandAction, HandAgent, HandPhase, Impedance, Perception, StopLatch, StopReason};
use nalgebra::{Point3, Vector3};
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// Counts of what the stream delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LiveStats {
    /// Datagrams received.
    pub received: u64,
    /// Accepted commands.
    pub accepted: u64,
    /// Dropped: not a message of the format.
    pub malformed: u64,
    /// Dropped: a NaN or infinite number.
    pub non_finite: u64,
    /// Dropped: `seq` not above the last accepted one, or implausibly far above it.
    pub out_of_order: u64,
    /// Messages never received: the gaps in `seq` between accepted messages.
    pub lost: u64,
    /// Steps whose force was clamped to `max_force`.
    pub clamped: u64,
}

/// The longest valid message, bytes (`18446744073709551615 target` and three numbers in full
/// precision fit in about 100): a longer datagram is malformed, never a truncated prefix.
pub const MAX_MESSAGE_BYTES: usize = 256;

/// The largest step up in `seq` that is believed (a million messages lost in a row is no stream).
pub const MAX_SEQ_JUMP: u64 = 1_000_000;

/// Default largest force a live hand applies, N (a firm push on a laparoscopic handle is
/// tens of newtons).
pub const DEFAULT_MAX_FORCE: f64 = 200.0;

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
    Release,
}

enum Parsed {
    Ok(u64, Command),
    Malformed,
    NonFinite,
}

/// Parses one datagram the way the live hand does (for tests and the fuzzer): `Some(seq)` for a
/// valid message, `None` for a malformed, over-long or non-finite one. Never panics.
pub fn parse_datagram(bytes: &[u8]) -> Option<u64> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return None;
    }
    match std::str::from_utf8(bytes).map_or(Parsed::Malformed, parse) {
        Parsed::Ok(seq, _) => Some(seq),
        _ => None,
    }
}

fn parse(text: &str) -> Parsed {
    let mut it = text.split_whitespace();
    let Some(Ok(seq)) = it.next().map(str::parse::<u64>) else {
        return Parsed::Malformed;
    };
    let kind = it.next();
    let nums: Vec<&str> = it.collect();
    let vector = |nums: &[&str]| -> Result<Vector3<f64>, Parsed> {
        if nums.len() != 3 {
            return Err(Parsed::Malformed);
        }
        let mut v = Vector3::zeros();
        for (slot, s) in v.iter_mut().zip(nums) {
            *slot = s.parse::<f64>().map_err(|_| Parsed::Malformed)?;
        }
        if v.iter().all(|x| x.is_finite()) {
            Ok(v)
        } else {
            Err(Parsed::NonFinite)
        }
    };
    let command = match kind {
        Some("force") => vector(&nums).map(Command::Force),
        Some("target") => vector(&nums).map(|v| Command::Target(Point3::from(v))),
        Some("release") if nums.is_empty() => Ok(Command::Release),
        _ => Err(Parsed::Malformed),
    };
    match command {
        Ok(c) => Parsed::Ok(seq, c),
        Err(p) => p,
    }
}

/// A hand driven by UDP messages.
#[derive(Debug)]
pub struct LiveHand {
    socket: UdpSocket,
    impedance: Impedance,
    stale_after: Duration,
    wait_first: Duration,
    started: Option<Instant>,
    last_accepted: Option<Instant>,
    last_seq: Option<u64>,
    command: Command,
    stats: LiveStats,
    stopped: StopLatch,
    max_force: f64,
}

impl LiveHand {
    /// Listens on `address`; `target` messages are pulled by `impedance`.
    pub fn bind(
        address: SocketAddr,
        impedance: Impedance,
        stale_after: Duration,
        wait_first: Duration,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(address)?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            impedance,
            stale_after,
            wait_first,
            started: None,
            last_accepted: None,
            last_seq: None,
            command: Command::Idle,
            stats: LiveStats::default(),
            stopped: StopLatch::default(),
            max_force: DEFAULT_MAX_FORCE,
        })
    }

    /// Clamps every force to `max_force` N (default: [`DEFAULT_MAX_FORCE`]).
    pub fn with_max_force(mut self, max_force: f64) -> Self {
        self.max_force = max_force;
        self
    }

    /// The address listened on (useful after binding port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// What the stream delivered so far.
    pub fn stats(&self) -> LiveStats {
        self.stats
    }

    fn drain(&mut self) {
        // Larger than any valid message, so an over-long datagram is seen as such (the kernel
        // truncates it to the buffer) instead of its prefix being parsed.
        let mut buf = [0u8; 4 * MAX_MESSAGE_BYTES];
        loop {
            match self.socket.recv_from(&mut buf) {
                Ok((n, _)) => {
                    self.stats.received += 1;
                    let parsed = if n > MAX_MESSAGE_BYTES {
                        Parsed::Malformed
                    } else {
                        std::str::from_utf8(&buf[..n]).map_or(Parsed::Malformed, parse)
                    };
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
                                self.stats.accepted += 1;
                                self.last_accepted = Some(Instant::now());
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
}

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
            return self.stopped.stop(StopReason::Stale);
        }
        let force = match self.command {
            Command::Idle => Vector3::zeros(),
            Command::Force(f) => f,
            Command::Target(x) => self.impedance.force(
                &x,
                &Vector3::zeros(),
                &p.handle_world,
                &p.handle_velocity_world,
            ),
            Command::Release => {
                return self.stopped.stop(StopReason::Released);
            }
        };
        // Scaled by the largest component first: |(1e308, 0, 0)| squared would overflow.
        let scale = force.amax();
        let force = if scale > 0.0 && scale * (force / scale).norm() > self.max_force {
            self.stats.clamped += 1;
            let unit = force / scale;
            unit * (self.max_force / unit.norm())
        } else {
            force
        };
        HandAction {
            force_world: force,
            phase: HandPhase::External,
            stop: None,
        }
    }

    fn target_world(&self) -> Option<Point3<f64>> {
        match self.command {
            Command::Target(x) => Some(x),
            _ => None,
        }
    }

    fn live_stats(&self) -> Option<LiveStats> {
        Some(self.stats)
    }
}
