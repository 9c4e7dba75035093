//! What a live hand's stream delivered, counted (a run's summary reports them).

use super::PassivityStats;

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
    /// Dropped: a NaN or infinite number, or a position beyond
    /// [`MAX_POSITION_M`](super::MAX_POSITION_M).
    pub non_finite: u64,
    /// Dropped: `seq` not above the last accepted one, or implausibly far above it.
    pub out_of_order: u64,
    /// Times the peer's sequence was started afresh after [`RESYNC_AFTER`](super::RESYNC_AFTER)
    /// out-of-order datagrams in a row (the last of them accepted).
    pub resyncs: u64,
    /// `position` commands whose velocity disagreed with the velocity their positions show:
    /// the coupling's damper used none of it.
    pub implausible_velocity: u64,
    /// Messages never received: the gaps in `seq` between accepted messages.
    pub lost: u64,
    /// Commands whose force was clamped to `max_force` (once per command, however many steps
    /// it acted).
    pub clamped: u64,
    /// Ignored: datagrams from an address other than the peer that has the handle.
    pub foreign: u64,
    /// Times a new peer took the handle from one silent for
    /// [`LiveHand::handover_after`](super::LiveHand::handover_after) (a device program restarted
    /// on another port).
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
    /// The passivity observer on the virtual coupling (and its controller, when on).
    pub passivity: PassivityStats,
}

impl LiveStats {
    /// Every dropped message.
    pub fn dropped(&self) -> u64 {
        self.malformed + self.non_finite + self.out_of_order
    }
}
