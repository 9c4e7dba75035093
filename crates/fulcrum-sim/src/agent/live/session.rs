//! The live session's rules, pure: which peer has the handle, which of its datagrams are
//! believed, and what each one counts. A datagram comes with its sender and its arrival time (no
//! socket, no clock read), so the fuzzer (`fuzz/fuzz_targets/session.rs`) and the tests drive
//! the rules with any sequence of datagrams.

use super::LiveStats;
use super::protocol::{Command, Parsed, Wire, parse_any};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// The largest step up in `seq` that is believed (a million messages lost in a row is no stream).
pub const MAX_SEQ_JUMP: u64 = 1_000_000;

/// Out-of-order datagrams from the peer that has the handle, in a row with none accepted between,
/// after which its stream is taken as restarted: the last of them is accepted and its `seq`
/// starts the sequence afresh (counted as a resync). One corrupt `seq` accepted first (say
/// `18446744073709551615`), or a sender restarted with a lower count than before, costs the
/// device this many datagrams instead of the trial (7 ms at 1 kHz); a stray late datagram among
/// accepted ones never comes near it.
pub const RESYNC_AFTER: u32 = 8;

/// The sequence and peer rules of one live hand.
#[derive(Debug, Clone)]
pub struct Session {
    handover_after: Duration,
    last_seq: Option<u64>,
    last_accepted: Option<Instant>,
    command: Command,
    /// The peer that has the handle, and the form it speaks.
    peer: Option<(SocketAddr, Wire)>,
    /// The peer's datagrams dropped as out of order since its last accepted one.
    out_of_order_run: u32,
    /// The peer's datagrams dropped for any reason since its last accepted one: they came, so
    /// the seqs they may have carried are not lost in transit.
    dropped_since: u64,
}

impl Session {
    /// A session where a peer silent for `handover_after` gives the handle to the next peer that
    /// sends a valid command.
    pub fn new(handover_after: Duration) -> Self {
        Self {
            handover_after,
            last_seq: None,
            last_accepted: None,
            command: Command::Idle,
            peer: None,
            out_of_order_run: 0,
            dropped_since: 0,
        }
    }

    /// Offers one datagram, `bytes` from `from`, arrived at `arrived`, counting it in `stats`:
    /// true when it is accepted (its command acts from now on).
    ///
    /// The rules (the module docs of [`super`] say them for users): a datagram that does not
    /// parse is dropped (malformed, non-finite); the first peer a command is accepted from has
    /// the handle, and another's datagrams are ignored (foreign) unless the peer has been
    /// silent for the handover time, when a valid command hands it over (the stream starts
    /// afresh); a `seq` must grow, by at most [`MAX_SEQ_JUMP`] (`0` restarts the sequence), the
    /// gaps counted as lost; [`RESYNC_AFTER`] out-of-order datagrams in a row resynchronise.
    pub fn offer(
        &mut self,
        stats: &mut LiveStats,
        from: SocketAddr,
        arrived: Instant,
        bytes: &[u8],
    ) -> bool {
        stats.received += 1;
        let (parsed, wire) = parse_any(bytes);
        if self.peer.is_some_and(|(p, _)| p != from) {
            let silent = self
                .last_accepted
                .is_none_or(|t| arrived.saturating_duration_since(t) >= self.handover_after);
            if !(silent && matches!(parsed, Parsed::Ok(..))) {
                stats.foreign += 1;
                return false;
            }
            // The new peer's stream starts afresh.
            stats.handovers += 1;
            self.last_seq = None;
            self.out_of_order_run = 0;
            self.dropped_since = 0;
        }
        let (seq, command) = match parsed {
            Parsed::Ok(seq, c) => (seq, c),
            Parsed::Malformed => {
                stats.malformed += 1;
                self.dropped_since += 1;
                return false;
            }
            Parsed::NonFinite => {
                stats.non_finite += 1;
                self.dropped_since += 1;
                return false;
            }
        };
        let in_order = match self.last_seq {
            None => true,
            Some(_) if seq == 0 => true,
            Some(last) => seq > last && seq - last <= MAX_SEQ_JUMP,
        };
        if in_order {
            if let Some(last) = self.last_seq
                && seq > last
            {
                // The seqs skipped, less the datagrams that came and were dropped.
                stats.lost += (seq - last - 1).saturating_sub(self.dropped_since);
            }
        } else if self.out_of_order_run + 1 >= RESYNC_AFTER {
            stats.resyncs += 1;
        } else {
            stats.out_of_order += 1;
            self.out_of_order_run += 1;
            self.dropped_since += 1;
            return false;
        }
        self.last_seq = Some(seq);
        self.command = command;
        self.peer = Some((from, wire));
        self.last_accepted = Some(arrived);
        self.out_of_order_run = 0;
        self.dropped_since = 0;
        stats.accepted += 1;
        true
    }

    /// The newest accepted command ([`Command::Idle`] before any).
    pub(crate) fn command(&self) -> Command {
        self.command
    }

    /// The last accepted command's seq (0 before any).
    pub fn last_seq(&self) -> u64 {
        self.last_seq.unwrap_or(0)
    }

    /// When the last command was accepted (it arrived).
    pub fn last_accepted(&self) -> Option<Instant> {
        self.last_accepted
    }

    /// The peer that has the handle, and the form it speaks.
    pub(crate) fn peer(&self) -> Option<(SocketAddr, Wire)> {
        self.peer
    }

    /// The time a peer must be silent before another takes the handle.
    pub fn handover_after(&self) -> Duration {
        self.handover_after
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    fn force(seq: u64) -> Vec<u8> {
        format!("{seq} force 0 0 1").into_bytes()
    }

    #[test]
    fn one_corrupt_first_seq_costs_the_device_a_few_datagrams_not_the_trial() {
        // The red team's case: a first datagram with seq 2^64 - 1 made every later command of the
        // real device "out of order" until the hand went stale.
        let mut s = Session::new(Duration::from_millis(125));
        let mut stats = LiveStats::default();
        let t0 = Instant::now();
        assert!(s.offer(&mut stats, at(9), t0, &force(u64::MAX)));
        let accepted: Vec<bool> = (1..=20)
            .map(|k| s.offer(&mut stats, at(9), t0, &force(k)))
            .collect();
        let first = accepted.iter().position(|a| *a).expect("resynchronised");
        assert_eq!(first + 1, RESYNC_AFTER as usize, "{accepted:?}");
        assert!(accepted[first..].iter().all(|a| *a), "in order after it");
        assert_eq!((stats.resyncs, stats.out_of_order), (1, 7), "{stats:?}");
        assert_eq!(s.last_seq(), 20);
        // Every datagram is counted once: accepted, dropped or foreign.
        assert_eq!(
            stats.received,
            stats.accepted + stats.dropped() + stats.foreign
        );
    }

    #[test]
    fn a_stray_late_datagram_among_accepted_ones_is_dropped_and_never_resynchronises() {
        let mut s = Session::new(Duration::from_millis(125));
        let mut stats = LiveStats::default();
        let t0 = Instant::now();
        for k in 1..=100u64 {
            assert!(s.offer(&mut stats, at(9), t0, &force(k * 2)));
            // The one before, late: out of order every time.
            assert!(!s.offer(&mut stats, at(9), t0, &force(k * 2 - 1)));
        }
        assert_eq!((stats.out_of_order, stats.resyncs), (100, 0));
        // Each accepted datagram after the first skipped one seq, but the late one came (and was
        // dropped): nothing was lost in transit.
        assert_eq!(stats.lost, 0);
        // A real gap is: 205 after 202 with nothing between (the late 199 covered 201's).
        assert!(s.offer(&mut stats, at(9), t0, &force(202)));
        assert!(s.offer(&mut stats, at(9), t0, &force(205)));
        assert_eq!(stats.lost, 2);
    }

    #[test]
    fn another_peer_takes_the_handle_only_from_a_silent_one() {
        let mut s = Session::new(Duration::from_millis(100));
        let mut stats = LiveStats::default();
        let t0 = Instant::now();
        assert!(s.offer(&mut stats, at(1), t0, &force(5)));
        assert!(!s.offer(&mut stats, at(2), t0 + Duration::from_millis(50), &force(1)));
        assert!(s.offer(
            &mut stats,
            at(2),
            t0 + Duration::from_millis(100),
            &force(1)
        ));
        assert_eq!((stats.foreign, stats.handovers), (1, 1));
        assert_eq!(s.peer().map(|p| p.0), Some(at(2)));
    }
}
