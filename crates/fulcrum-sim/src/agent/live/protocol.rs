//! The live protocol's wire format, pure: a command datagram parsed (text or binary) and a state
//! message written. No socket and no clock: the fuzzer (`fuzz/fuzz_targets/datagram.rs`) and the
//! tests drive it with bytes. The format is written down in [`super`] (the module's docs), and
//! [`STATE_FIELDS`] names the state's fields in order.

use crate::agent::{HandFeedback, HandPhase, StopReason};
use nalgebra::{Point3, Vector3};

/// The longest valid message, bytes (`18446744073709551615 position` and six numbers in full
/// precision fit in about 160): a longer datagram is malformed, never a truncated prefix.
pub const MAX_MESSAGE_BYTES: usize = 256;

/// The binary protocol's version (byte 0 of every frame).
pub const PROTOCOL_VERSION: u8 = 1;

/// The largest coordinate of a streamed position or target, m (and of a velocity, m/s): a
/// robot's workspace is a metre; 1e300 m is a corrupt number, not a command.
pub const MAX_POSITION_M: f64 = 100.0;

/// A binary state frame's length, bytes.
pub const STATE_BYTES: usize = 2 + 8 + 8 + 18 * 8 + 8 + 2;

const KIND_FORCE: u8 = 1;
const KIND_TARGET: u8 = 2;
const KIND_POSITION: u8 = 3;
const KIND_RELEASE: u8 = 4;
/// The kind byte of a state frame.
pub const KIND_STATE: u8 = 128;

/// The fields of a state message after `seq` (and, in text, the word `state`), in order, text
/// and binary alike, with their widths in numbers: the layout written once (a test holds both
/// forms to it).
pub const STATE_FIELDS: [(&str, usize); 10] = [
    ("t", 1),
    ("handle", 3),
    ("handle_velocity", 3),
    ("force", 3),
    ("tip_estimate", 3),
    ("tip_true", 3),
    ("fulcrum_estimate", 3),
    ("penetration", 1),
    ("phase", 1),
    ("stop", 1),
];

/// A command, as parsed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Command {
    Idle,
    Force(Vector3<f64>),
    Target(Point3<f64>),
    Position(Point3<f64>, Option<Vector3<f64>>),
    Release,
}

/// The form a peer speaks in (and is answered in).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Wire {
    Text,
    Binary,
}

/// What a datagram is.
pub(crate) enum Parsed {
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

/// A datagram parsed, and the form it came in.
pub(crate) fn parse_any(bytes: &[u8]) -> (Parsed, Wire) {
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
        Some(StopReason::TooFast { .. }) => 6,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_forms_of_the_state_follow_the_one_layout() {
        let numbers: usize = STATE_FIELDS.iter().map(|(_, n)| n).sum();
        let m = StateMessage {
            seq: 7,
            feedback: HandFeedback {
                t: 1.5,
                handle_world: Point3::new(0.0, 0.0, 0.3),
                handle_velocity_world: Vector3::zeros(),
                haptic_force_world: Vector3::zeros(),
                tip_estimate_world: None,
                tip_true_world: Point3::new(0.0, 0.0, -0.1),
                fulcrum_estimate_world: None,
                wall_penetration_true: None,
                phase: HandPhase::External,
                stop: None,
            },
            force_world: Vector3::zeros(),
        };
        // Text: seq, `state`, then every field's numbers (phase and stop one word each).
        assert_eq!(m.text().split_whitespace().count(), 2 + numbers);
        // Binary: version, kind and seq, then 8 bytes a number but one byte each for phase and
        // stop.
        assert_eq!(STATE_BYTES, 2 + 8 + 8 * (numbers - 2) + 2);
        assert_eq!(m.binary().len(), STATE_BYTES);
    }
}
