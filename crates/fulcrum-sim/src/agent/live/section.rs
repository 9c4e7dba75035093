//! `[agent] kind = "live"`: the scene section of a live hand, with its defaults.

use crate::agent::{StopCriterion, default_hand_damping, default_hand_stiffness, live};
use crate::range::{ForceLimit, NonNegative, Positive, Timeout};
use serde::{Deserialize, Serialize};

/// `[agent] kind = "live"`: hand commands over UDP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveSection {
    /// Address to listen on (default: `127.0.0.1:7070`).
    #[serde(default = "default_live_address")]
    pub address: String,
    /// Stiffness pulling the handle to a streamed target, N/m (default: 400).
    #[serde(default = "default_hand_stiffness")]
    pub stiffness: NonNegative,
    /// Damping, N·s/m (default: 20).
    #[serde(default = "default_hand_damping")]
    pub damping: NonNegative,
    /// Let go when no message came for this long, s of wall-clock time (default: 0.25).
    #[serde(default = "default_stale_after")]
    pub stale_after: Timeout,
    /// Wait this long for the first message, s (default: 10).
    #[serde(default = "default_wait_first")]
    pub wait_first: Timeout,
    /// Largest force applied, N; larger ones are clamped and counted (default: 200).
    #[serde(default = "default_max_force")]
    pub max_force: ForceLimit,
    /// The virtual coupling of a streamed device `position`, N/m (default: 1000).
    #[serde(default = "default_coupling_stiffness")]
    pub coupling_stiffness: NonNegative,
    /// Its damping, N·s/m (default: 10). It must be above `coupling_stiffness · dt / 2`, the
    /// coupling's passivity bound at the scene's time step (a scene below it is refused).
    #[serde(default = "default_coupling_damping")]
    pub coupling_damping: NonNegative,
    /// Let go as unsafe when the handle moves faster than this, m/s (default: 1): a device or a
    /// coupling out of control, not a hand.
    #[serde(default = "default_max_handle_speed")]
    pub max_handle_speed: Positive,
    /// Answer the peer with a state message every this many steps (default: 1; 0: never).
    #[serde(default = "default_reply_every")]
    pub reply_every: u32,
    /// Listen on an address other than loopback (default: false: a scene cannot open the
    /// simulation to the network by accident).
    #[serde(default)]
    pub allow_remote: bool,
    /// Let go as unsafe when the contact vibrates, as the scripted subject does (default:
    /// true): the trial is scored like a scripted one.
    #[serde(default = "default_true")]
    pub unsafe_stop: bool,
    /// The unsafe-contact criterion (the scripted subject's `[agent.stop]`; its grace time
    /// counts from the first step the robot renders a force at the handle).
    #[serde(default)]
    pub stop: StopCriterion,
    /// The passivity controller on the virtual coupling (default: false): on a step where the
    /// passivity observer sees the coupling active (the energy the device put in negative), the
    /// device displays the damping that dissipates the excess (Hannaford & Ryu 2002). The
    /// observer runs either way.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub passivity_controller: bool,
}

fn default_true() -> bool {
    true
}

impl Default for LiveSection {
    fn default() -> Self {
        Self {
            address: default_live_address(),
            stiffness: default_hand_stiffness(),
            damping: default_hand_damping(),
            stale_after: default_stale_after(),
            wait_first: default_wait_first(),
            max_force: default_max_force(),
            coupling_stiffness: default_coupling_stiffness(),
            coupling_damping: default_coupling_damping(),
            max_handle_speed: default_max_handle_speed(),
            reply_every: default_reply_every(),
            allow_remote: false,
            unsafe_stop: true,
            stop: StopCriterion::default(),
            passivity_controller: false,
        }
    }
}

fn default_live_address() -> String {
    "127.0.0.1:7070".into()
}
fn default_stale_after() -> Timeout {
    Timeout::of(0.25)
}
fn default_max_force() -> ForceLimit {
    ForceLimit::of(live::DEFAULT_MAX_FORCE)
}
fn default_coupling_stiffness() -> NonNegative {
    NonNegative::of(live::DEFAULT_COUPLING.stiffness)
}
fn default_coupling_damping() -> NonNegative {
    NonNegative::of(live::DEFAULT_COUPLING.damping)
}
fn default_max_handle_speed() -> Positive {
    Positive::of(live::DEFAULT_MAX_HANDLE_SPEED)
}
fn default_reply_every() -> u32 {
    1
}
fn default_wait_first() -> Timeout {
    Timeout::of(10.0)
}
