//! What `info` reports after a step ([`TaskInfo`]).

use super::{Ending, Score, TaskEnv, Terms};

/// The state reported in `info` after a step (SI, world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskInfo {
    /// Simulated time, s.
    pub t: f64,
    /// Env steps of the episode so far.
    pub env_steps: u64,
    /// True tip, m.
    pub true_tip: [f64; 3],
    /// True fulcrum (incision), m.
    pub true_fulcrum: [f64; 3],
    /// True wrist, m.
    pub true_wrist: [f64; 3],
    /// Signed insertion depth along the shaft, m.
    pub insertion_depth: f64,
    /// HapticWall: true penetration into the wall, m (NaN otherwise).
    pub penetration: f64,
    /// HapticWall: new ground slid in soft contact, m.
    pub slid: f64,
    /// HapticWall: the share of the reach slid in soft contact.
    pub contact_share: f64,
    /// HapticWall: the vibration measure felt at the handle, N.
    pub vibration: f64,
    /// FulcrumCircle: the scored estimate's error, m (capped).
    pub error: f64,
    /// The body wall's force on the instrument at the incision, N (its magnitude).
    pub body_wall_force: f64,
    /// The hand's force on the handle, N.
    pub hand_force: [f64; 3],
    /// The last step's reward by term.
    pub terms: Terms,
    /// How the episode ended, if it has.
    pub ending: Option<Ending>,
    /// The episode is over: ended, or at its length.
    pub over: bool,
    /// An episode ending here reached the task's goal (HapticWall: it ended in success;
    /// FulcrumCircle: it has not ended in failure and the estimate is within `success_error`
    /// now). The same on every step whatever truncates the episode: this env at its
    /// `max_steps`, Gymnasium's `TimeLimit`, or the caller.
    pub is_success: bool,
}

impl TaskEnv {
    /// What `info` holds after the last step.
    pub fn info(&self) -> TaskInfo {
        let truth = self.world.truth();
        let ep = &self.episode;
        let over = ep.ending.is_some() || ep.env_steps >= self.max_steps;
        let (penetration, slid, share, vibration, error) = match &ep.score {
            Score::Haptic(s) => (
                self.world
                    .virtual_wall()
                    .map_or(f64::NAN, |w| w.penetration(&truth.tip_world)),
                s.slid(),
                s.contact_share(),
                s.vibration().unwrap_or(0.0),
                f64::NAN,
            ),
            Score::Circle(s) => (f64::NAN, f64::NAN, f64::NAN, f64::NAN, s.error()),
        };
        TaskInfo {
            t: self.world.steps() as f64 * self.world.dt(),
            env_steps: ep.env_steps,
            true_tip: truth.tip_world.into(),
            true_fulcrum: truth.incision_world.into(),
            true_wrist: truth.wrist_world.into(),
            insertion_depth: truth.insertion_depth(),
            penetration,
            slid,
            contact_share: share,
            vibration,
            error,
            body_wall_force: ep.last.map_or(0.0, |r| r.body_wall_force_world.norm()),
            hand_force: ep.hand_force.into(),
            terms: ep.terms,
            ending: ep.ending,
            over,
            // Judged on the state, not on who ends the episode: Gymnasium's TimeLimit (through
            // `gym.make`) truncates an episode that this env, built with 1e8 steps, would not.
            is_success: match &ep.score {
                Score::Haptic(_) => ep.ending.is_some_and(Ending::is_success),
                Score::Circle(s) => ep.ending.is_none() && s.succeeded(),
            },
        }
    }
}
