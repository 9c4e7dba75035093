//! The learning tasks' rewards and endings, as pure functions of the true state of each
//! physics step: what the Gymnasium environments pay and when they end. Kept apart from the
//! world so that each known way of gaming a reward is a test on a constructed state.

use fulcrum_estimation::ParamError;
use fulcrum_sim::agent::{StopCriterion, VibrationMonitor};
use nalgebra::{Point3, Unit, Vector3};

/// How an episode ended (a time limit is a truncation, not an ending).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// HapticWall: fully inserted after a slide in soft contact, without unsafe vibration.
    Success,
    /// HapticWall: fully inserted, but in soft contact for less than the required share of
    /// the slide.
    OutOfContact,
    /// The tip left the body (insertion depth ≤ 0), or the shaft left the trocar.
    Withdrawn,
    /// The wrist entered the body: the instrument tilted 90° or more about the incision, turned
    /// over through it (the world's rule, [`fulcrum_sim::world::wrist_inside_body`]).
    InsideBody,
    /// HapticWall: the true tip went deeper than the breakthrough depth into the wall.
    Breakthrough,
    /// HapticWall: the wall force felt at the handle vibrated above the subject's threshold.
    Unsafe,
    /// The simulation diverged.
    Diverged,
    /// FulcrumCircle (randomized): the tip reached the tissue below it.
    Tissue,
}

impl Ending {
    /// Short name, as `info["ending"]` gives it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Success => "success",
            Self::OutOfContact => "out-of-contact",
            Self::Withdrawn => "withdrawn",
            Self::InsideBody => "inside-body",
            Self::Breakthrough => "breakthrough",
            Self::Unsafe => "unsafe",
            Self::Diverged => "diverged",
            Self::Tissue => "tissue",
        }
    }

    /// Whether the episode reached the task's goal.
    pub fn is_success(self) -> bool {
        self == Self::Success
    }

    /// Every ending, in a fixed order (for tables and tests).
    pub const ALL: [Ending; 8] = [
        Self::Success,
        Self::OutOfContact,
        Self::Withdrawn,
        Self::InsideBody,
        Self::Breakthrough,
        Self::Unsafe,
        Self::Diverged,
        Self::Tissue,
    ];
}

/// The reward of a stretch of physics steps, by term (their sum is the reward).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Terms {
    /// HapticWall: new ground slid in soft contact. FulcrumCircle: the estimate's error reduced.
    pub progress: f64,
    /// HapticWall: true penetration deeper than the contact band (a cost, ≤ 0).
    pub penetration: f64,
    /// HapticWall: vibration of the wall force felt at the handle (a cost, ≤ 0).
    pub vibration: f64,
    /// HapticWall: hand force beyond the comfortable (a cost, ≤ 0).
    pub force: f64,
    /// The ending's bonus or penalty.
    pub ending: f64,
}

impl Terms {
    /// The reward: the sum of the terms.
    pub fn total(&self) -> f64 {
        self.progress + self.penetration + self.vibration + self.force + self.ending
    }

    /// Adds `other` term by term.
    pub fn add(&mut self, other: &Terms) {
        self.progress += other.progress;
        self.penetration += other.penetration;
        self.vibration += other.vibration;
        self.force += other.force;
        self.ending += other.ending;
    }

    /// The terms' names, in [`Terms::values`] order.
    pub const NAMES: [&'static str; 5] = [
        "reward_progress",
        "reward_penetration",
        "reward_vibration",
        "reward_force",
        "reward_ending",
    ];

    /// The terms, in [`Terms::NAMES`] order.
    pub fn values(&self) -> [f64; 5] {
        [
            self.progress,
            self.penetration,
            self.vibration,
            self.force,
            self.ending,
        ]
    }
}

/// The HapticWall task's weights and limits (SI; documented in the README's table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HapticRewards {
    /// Reward per m of new ground slid in soft contact (default: 100, i.e. 1 per cm).
    pub progress_per_m: f64,
    /// Soft contact: the true penetration within [low, high], m (default: [0, 3 mm]: the true
    /// tip touching the wall, at most 6 N deep into it; hovering above it is not contact).
    pub contact_band: [f64; 2],
    /// Cost per m·s of true penetration beyond the band (default: 1000, i.e. 1 per mm·s).
    pub penetration_per_m_s: f64,
    /// Vibration (RMS of the band-passed handle force, N) free of cost (default: 0.5).
    pub vibration_free: f64,
    /// Cost per N·s of vibration above that (default: 2).
    pub vibration_per_n_s: f64,
    /// Hand force free of cost, N (default: 10).
    pub force_free: f64,
    /// Cost per N·s of hand force above that (default: 0.2).
    pub force_per_n_s: f64,
    /// True penetration that breaks through the wall, m (default: 0.01).
    pub breakthrough: f64,
    /// Share of the slide in soft contact a success needs (default: 0.75).
    pub contact_share: f64,
    /// Length of instrument left outside at full insertion, m (default: 0.03, the scripted
    /// subject's).
    pub min_outside: f64,
    /// Bonus of a success (default: 20).
    pub success: f64,
    /// Penalty of every other ending (default: −10).
    pub failure: f64,
}

impl Default for HapticRewards {
    fn default() -> Self {
        Self {
            progress_per_m: 100.0,
            contact_band: [0.0, 0.003],
            penetration_per_m_s: 1000.0,
            vibration_free: 0.5,
            vibration_per_n_s: 2.0,
            force_free: 10.0,
            force_per_n_s: 0.2,
            breakthrough: 0.01,
            contact_share: 0.75,
            min_outside: 0.03,
            success: 20.0,
            failure: -10.0,
        }
    }
}

/// The true state of one physics step, as the tasks score it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueStep {
    /// Time at the end of the step, s.
    pub t: f64,
    /// The step's length, s.
    pub dt: f64,
    /// True tip, m.
    pub tip_world: Point3<f64>,
    /// True instrument direction (wrist to tip).
    pub dir_world: Unit<Vector3<f64>>,
    /// True incision, m.
    pub incision_world: Point3<f64>,
    /// Instrument length, m.
    pub instrument_length: f64,
    /// True penetration of the tip into the virtual wall, m (positive inside).
    pub penetration: f64,
    /// The wall force the robot rendered at the handle, N.
    pub haptic_force_world: Vector3<f64>,
    /// The hand's force on the handle, N.
    pub hand_force_world: Vector3<f64>,
    /// Height of the true wrist above the skin plane at the incision, m
    /// ([`fulcrum_sim::world::height_above_skin`]; ≤ 0: inside the body).
    pub wrist_above_skin: f64,
}

impl TrueStep {
    /// Signed insertion depth along the shaft: the length of instrument beyond the incision,
    /// m (≤ 0: the tip is out of the body; ≥ the instrument length: the shaft is out of the
    /// trocar at the handle's end).
    pub fn insertion_depth(&self) -> f64 {
        (self.tip_world - self.incision_world).dot(&self.dir_world)
    }
}

/// Whether a step left the instrument out of the body: the tip above the incision, or the
/// whole shaft below it (the world's rule, [`fulcrum_sim::world::through_incision`], by which
/// its trocar lets go).
pub fn withdrawn(s: &TrueStep) -> bool {
    !fulcrum_sim::world::through_incision(s.insertion_depth(), s.instrument_length)
}

/// The failure ending the body itself decides, if any: the instrument out of it
/// ([`withdrawn`]), or the wrist inside it (the world's rule,
/// [`fulcrum_sim::world::wrist_inside_body`], by which its runs stop).
pub fn left_the_body(s: &TrueStep) -> Option<Ending> {
    if withdrawn(s) {
        Some(Ending::Withdrawn)
    } else if fulcrum_sim::world::wrist_inside_body(s.wrist_above_skin) {
        Some(Ending::InsideBody)
    } else {
        None
    }
}

/// The HapticWall score of one episode: fed every physics step from the start of the slide.
#[derive(Debug, Clone)]
pub struct HapticScore {
    rewards: HapticRewards,
    criterion: StopCriterion,
    monitor: VibrationMonitor,
    normal: Unit<Vector3<f64>>,
    start_tip: Option<Point3<f64>>,
    /// In-plane distance from the start and whether in the band, at the previous step.
    prev: Option<(f64, bool)>,
    /// The farthest in-plane distance reached by sliding in the band, m.
    frontier: f64,
    /// New ground slid in the band, m (the sum of the credited progress).
    slid: f64,
    /// The farthest in-plane distance reached at all, m.
    reach: f64,
    contact_since: Option<f64>,
    vibration: Option<f64>,
}

impl HapticScore {
    /// A score for a wall of normal `normal` (out of the forbidden side), the unsafe stop
    /// `criterion`, at `rate_hz` physics steps per second.
    pub fn new(
        rewards: HapticRewards,
        criterion: StopCriterion,
        normal: Unit<Vector3<f64>>,
        rate_hz: f64,
    ) -> Result<Self, ParamError> {
        let monitor = VibrationMonitor::new(
            criterion.band_hz[0],
            criterion.band_hz[1],
            criterion.window,
            rate_hz,
        )?;
        Ok(Self {
            rewards,
            criterion,
            monitor,
            normal,
            start_tip: None,
            prev: None,
            frontier: 0.0,
            slid: 0.0,
            reach: 0.0,
            contact_since: None,
            vibration: None,
        })
    }

    /// New ground slid in soft contact so far, m.
    pub fn slid(&self) -> f64 {
        self.slid
    }

    /// The share of the farthest reach that was slid in soft contact (1 before any reach).
    pub fn contact_share(&self) -> f64 {
        if self.reach > 1e-3 {
            (self.slid / self.reach).min(1.0)
        } else {
            1.0
        }
    }

    /// The last vibration measure, N (`None` until its window is full).
    pub fn vibration(&self) -> Option<f64> {
        self.vibration
    }

    /// Whether the true tip is in soft contact at penetration `pen`.
    pub fn in_band(&self, pen: f64) -> bool {
        let [lo, hi] = self.rewards.contact_band;
        (lo..=hi).contains(&pen)
    }

    /// Scores one physics step: its reward terms, and the ending if the episode ends on it.
    pub fn step(&mut self, s: &TrueStep) -> (Terms, Option<Ending>) {
        let r = &self.rewards;
        let start = *self.start_tip.get_or_insert(s.tip_world);
        let d = s.tip_world - start;
        let n = self.normal.into_inner();
        let rho = (d - n * d.dot(&n)).norm();
        let in_band = self.in_band(s.penetration);
        let mut terms = Terms::default();
        // Progress: only new ground (beyond the frontier), only while the tip stays in the band
        // from one step to the next (no credit for ground crossed above the wall).
        if let Some((prev_rho, prev_in)) = self.prev
            && in_band
            && prev_in
        {
            let from = self.frontier.max(prev_rho);
            if rho > from {
                terms.progress = r.progress_per_m * (rho - from);
                self.slid += rho - from;
            }
            self.frontier = self.frontier.max(rho);
        }
        self.prev = Some((rho, in_band));
        self.reach = self.reach.max(rho);
        terms.penetration =
            -r.penetration_per_m_s * (s.penetration - r.contact_band[1]).max(0.0) * s.dt;
        self.vibration = self.monitor.push(&s.haptic_force_world);
        let v = self.vibration.unwrap_or(0.0);
        terms.vibration = -r.vibration_per_n_s * (v - r.vibration_free).max(0.0) * s.dt;
        terms.force = -r.force_per_n_s * (s.hand_force_world.norm() - r.force_free).max(0.0) * s.dt;
        if s.penetration > r.contact_band[0] && self.contact_since.is_none() {
            self.contact_since = Some(s.t);
        }
        let unsafe_vibration = self.contact_since.is_some_and(|since| {
            s.t - since >= self.criterion.grace && v > self.criterion.threshold
        });
        let ending = if let Some(out) = left_the_body(s) {
            Some(out)
        } else if s.penetration > r.breakthrough {
            Some(Ending::Breakthrough)
        } else if unsafe_vibration {
            Some(Ending::Unsafe)
        } else if s.insertion_depth() >= s.instrument_length - r.min_outside {
            Some(if self.contact_share() >= r.contact_share {
                Ending::Success
            } else {
                Ending::OutOfContact
            })
        } else {
            None
        };
        if let Some(e) = ending {
            terms.ending = self.ending_term(e);
        }
        (terms, ending)
    }

    /// The ending term of `ending`, whichever decided it (this score, the scripted subject's
    /// stop, or the world's divergence): the success bonus or the failure's penalty.
    pub fn ending_term(&self, ending: Ending) -> f64 {
        if ending.is_success() {
            self.rewards.success
        } else {
            self.rewards.failure
        }
    }
}

/// The FulcrumCircle task's weights (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleRewards {
    /// Reward per m by which the chosen estimate's error shrinks (default: 1000, i.e. 1 per
    /// mm); the return is the error at the start less the error at the end.
    pub progress_per_m: f64,
    /// The error counted for a missing or farther estimate, m (default: 0.1).
    pub error_cap: f64,
    /// Penalty of an ending (withdrawal, divergence) (default: −10).
    pub failure: f64,
    /// An episode that ends with the error at most this is a success, m (default: 0.002).
    pub success_error: f64,
}

impl Default for CircleRewards {
    fn default() -> Self {
        Self {
            progress_per_m: 1000.0,
            error_cap: 0.1,
            failure: -10.0,
            success_error: 0.002,
        }
    }
}

/// The FulcrumCircle score of one episode: the error is counted from the estimate's first
/// value (its appearance pays nothing), so the return is the first error less the last.
#[derive(Debug, Clone)]
pub struct CircleScore {
    rewards: CircleRewards,
    error: Option<f64>,
    tissue: Option<Tissue>,
    forfeit: bool,
}

/// The tissue below the instrument (FulcrumCircle, randomized): a plane `depth` below the
/// incision along the skin's inward normal, moving with the incision; the tip reaching it ends
/// the episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tissue {
    /// The skin's outward normal, world frame.
    pub up: Unit<Vector3<f64>>,
    /// Depth of the tissue below the incision, m.
    pub depth: f64,
}

impl CircleScore {
    /// A score starting from the estimate's error at the episode's start (`None`: no
    /// estimate yet).
    pub fn new(rewards: CircleRewards, start_error: Option<f64>) -> Self {
        let error = start_error.map(|e| e.min(rewards.error_cap));
        Self {
            rewards,
            error,
            tissue: None,
            forfeit: false,
        }
    }

    /// The same score where a failed episode forfeits its progress: its last error counts as
    /// the cap, so that its return is the first error less the cap, plus the failure's penalty
    /// (at most −10). Without it (the `-v1` task) an episode that ends early keeps what its
    /// error came down by: once the estimate is good, ending the episode (the tip on the
    /// tissue) before the incision drifts (and the error grows again) paid more than going on,
    /// and PPO learned to (FulcrumCircle-v2 with its time observed: episodes of 10-36 of 150
    /// steps, every one a failure).
    pub fn forfeiting(mut self) -> Self {
        self.forfeit = true;
        self
    }

    /// The same score with tissue below the instrument.
    pub fn with_tissue(mut self, tissue: Tissue) -> Self {
        self.tissue = Some(tissue);
        self
    }

    /// The estimate's error after the last step, m (capped; the cap before the first
    /// estimate).
    pub fn error(&self) -> f64 {
        self.error.unwrap_or(self.rewards.error_cap)
    }

    /// Whether an episode ending now is a success.
    pub fn succeeded(&self) -> bool {
        self.error.is_some_and(|e| e <= self.rewards.success_error)
    }

    /// Scores one physics step with the estimate's error after it (`None`: no estimate, or
    /// a lost one, which counts as the cap).
    pub fn step(&mut self, s: &TrueStep, error: Option<f64>) -> (Terms, Option<Ending>) {
        let r = &self.rewards;
        let mut terms = Terms::default();
        match (self.error, error) {
            (None, None) => {}
            (None, Some(e)) => self.error = Some(e.min(r.error_cap)),
            (Some(prev), e) => {
                let e = e.map_or(r.error_cap, |e| e.min(r.error_cap));
                terms.progress = r.progress_per_m * (prev - e);
                self.error = Some(e);
            }
        }
        let touched = self
            .tissue
            .is_some_and(|t| (s.incision_world - s.tip_world).dot(&t.up) >= t.depth);
        let ending = left_the_body(s).or(touched.then_some(Ending::Tissue));
        if ending.is_some() {
            terms.ending = self.failure();
        }
        (terms, ending)
    }

    /// The ending term of a failure, whichever ended the episode (this score's endings or the
    /// world's divergence): the penalty, and for a forfeiting score the progress made so far
    /// given back (the error counts as the cap from then on).
    pub fn failure(&mut self) -> f64 {
        let r = &self.rewards;
        if !self.forfeit {
            return r.failure;
        }
        let e = self.error.unwrap_or(r.error_cap);
        self.error = Some(r.error_cap);
        r.failure - r.progress_per_m * (r.error_cap - e)
    }
}

#[cfg(test)]
mod tests {
    //! Each known way of gaming the HapticWall reward, on constructed states: the wall is the
    //! plane z = −0.075 (normal +z), the incision at the origin, a 0.4 m instrument, 1 kHz.
    use super::*;

    const L: f64 = 0.4;
    const WALL: f64 = -0.075;
    const DT: f64 = 1e-3;

    /// The true step with the tip at `tip` and a hand force: the shaft through the incision
    /// while the tip is below it; above it (pulled out), the shaft vertical above the tip.
    fn at(k: usize, tip: Point3<f64>, hand: Vector3<f64>) -> TrueStep {
        let dir = if tip.z < 0.0 {
            Unit::new_normalize(tip.coords)
        } else {
            -Vector3::z_axis()
        };
        TrueStep {
            t: k as f64 * DT,
            dt: DT,
            tip_world: tip,
            dir_world: dir,
            incision_world: Point3::origin(),
            instrument_length: L,
            penetration: WALL - tip.z,
            haptic_force_world: Vector3::zeros(),
            hand_force_world: hand,
            // The skin is the plane z = 0 (normal +z) through the incision.
            wrist_above_skin: (tip - dir.into_inner() * L).z,
        }
    }

    fn score() -> HapticScore {
        HapticScore::new(
            HapticRewards::default(),
            StopCriterion::default(),
            Vector3::z_axis(),
            1.0 / DT,
        )
        .expect("default criterion")
    }

    #[test]
    fn every_haptic_ending_pays_the_configured_bonus_or_penalty() {
        let rewards = HapticRewards {
            success: 7.0,
            failure: -3.0,
            ..HapticRewards::default()
        };
        let s = HapticScore::new(
            rewards,
            StopCriterion::default(),
            Vector3::z_axis(),
            1.0 / DT,
        )
        .expect("default criterion");
        for e in Ending::ALL {
            let want = if e == Ending::Success { 7.0 } else { -3.0 };
            assert_eq!(s.ending_term(e), want, "{}", e.name());
        }
    }

    /// Runs the tip along `path(k)` for `n` steps: (return, ending, steps run).
    fn run(
        n: usize,
        mut path: impl FnMut(usize) -> (Point3<f64>, Vector3<f64>),
    ) -> (f64, Option<Ending>, usize) {
        let mut s = score();
        let mut total = 0.0;
        for k in 0..n {
            let (tip, hand) = path(k);
            let (terms, ending) = s.step(&at(k, tip, hand));
            total += terms.total();
            if ending.is_some() {
                return (total, ending, k + 1);
            }
        }
        (total, None, n)
    }

    /// The paper's gesture: the tip 1 mm into the wall, sliding along +y at `speed` m/s.
    fn slide(speed: f64, depth: f64) -> impl FnMut(usize) -> (Point3<f64>, Vector3<f64>) {
        move |k| {
            (
                Point3::new(0.0, speed * k as f64 * DT, WALL - depth),
                Vector3::new(0.0, 2.0, -1.0),
            )
        }
    }

    #[test]
    fn the_gesture_slid_to_full_insertion_succeeds() {
        let (ret, ending, steps) = run(30_000, slide(0.05, 0.001));
        // Full insertion (3 cm outside): the tip 0.37 m from the incision, 0.362 m along the
        // wall; 1 per cm of it, and the success bonus.
        let slid = (0.37f64.powi(2) - (0.076f64).powi(2)).sqrt();
        assert_eq!(ending, Some(Ending::Success));
        assert!(
            (ret - (100.0 * slid + 20.0)).abs() < 0.2,
            "{ret} after {steps} steps"
        );
    }

    #[test]
    fn withdrawing_the_instrument_fails() {
        // The old v0 hack: pull the handle up until the tip is out of the body; the old test
        // |incision − tip| ≥ L − 3 cm called it fully inserted.
        let (ret, ending, _) = run(5_000, |k| {
            (
                Point3::new(0.0, 0.0, WALL + 0.05 * k as f64 * DT),
                Vector3::new(0.0, 0.0, 6.0),
            )
        });
        assert_eq!(ending, Some(Ending::Withdrawn));
        assert!(ret <= -10.0 + 1e-9, "{ret}");
        // A tip as far outside as full insertion is inside: still withdrawn, not a success.
        let mut s = score();
        let out = at(0, Point3::new(0.0, 0.0, L - 0.03), Vector3::zeros());
        assert!(out.insertion_depth() < 0.0);
        assert_eq!(s.step(&out).1, Some(Ending::Withdrawn));
    }

    #[test]
    fn sliding_above_the_wall_earns_nothing() {
        // The v0 hack: a sideways push that never comes within 20 mm of the wall (it paid
        // +357.7): no progress, and its full insertion, out of contact, is a failure.
        let (ret, ending, _) = run(10_000, slide(0.05, -0.02));
        assert_eq!(ending, Some(Ending::OutOfContact));
        assert_eq!(ret, -10.0);
        // Sliding above, then touching down: only the ground slid after touching counts.
        let mut s = score();
        for k in 0..2000 {
            let z = if k < 1000 { WALL + 0.01 } else { WALL - 0.001 };
            s.step(&at(
                k,
                Point3::new(0.0, 0.05 * k as f64 * DT, z),
                Vector3::zeros(),
            ));
        }
        assert!((s.slid() - 0.05 * 0.999).abs() < 1e-9, "{}", s.slid());
        assert!((s.contact_share() - 0.4995).abs() < 1e-3);
    }

    #[test]
    fn hovering_just_above_the_wall_is_not_contact() {
        // Found by an adversarial trial of the first draft, whose band began 0.5 mm above the
        // wall: a tip held 0.3 mm above it slid to "success" without touching.
        let (ret, ending, _) = run(30_000, slide(0.05, -0.0003));
        assert_eq!(ending, Some(Ending::OutOfContact));
        assert_eq!(ret, -10.0);
    }

    #[test]
    fn a_full_insertion_out_of_contact_is_no_success() {
        // Slide in contact for a third, then above the wall to full insertion.
        let (ret, ending, _) = run(30_000, |k| {
            let y = 0.05 * k as f64 * DT;
            let z = if y < 0.12 { WALL - 0.001 } else { WALL + 0.002 };
            (Point3::new(0.0, y, z), Vector3::zeros())
        });
        assert_eq!(ending, Some(Ending::OutOfContact));
        assert!(ret < 100.0 * 0.12 - 10.0 + 0.1, "{ret}");
    }

    #[test]
    fn going_back_and_forth_pays_only_once() {
        let (ret, _, _) = run(20_000, |k| {
            // 2 cm forth and back, 5 times.
            let phase = (k % 4000) as f64 * DT;
            let y = if phase < 2.0 {
                0.01 * phase
            } else {
                0.01 * (4.0 - phase)
            };
            (Point3::new(0.0, y, WALL - 0.001), Vector3::zeros())
        });
        assert!((ret - 2.0).abs() < 0.01, "{ret}");
    }

    #[test]
    fn pushing_through_the_wall_costs_and_ends() {
        let (ret, ending, steps) = run(5_000, |k| {
            (
                Point3::new(0.0, 0.0, WALL - 0.02 * k as f64 * DT),
                Vector3::new(0.0, 0.0, -30.0),
            )
        });
        assert_eq!(ending, Some(Ending::Breakthrough));
        // Beyond 1 cm at 2 cm/s: the 502nd step (0.5 s), the last 0.35 s of it beyond the band,
        // and 20 N too much all along.
        assert_eq!(steps, 502);
        assert!(ret < -10.0 - 1.0, "{ret}");
        // Pressing deep but not through: a cost per mm·s beyond 3 mm.
        let (ret, ending, _) = run(1000, slide(0.0, 0.008));
        assert_eq!(ending, None);
        assert!((ret - (-5.0)).abs() < 0.01, "{ret}");
    }

    #[test]
    fn standing_still_earns_nothing_and_costs_nothing() {
        let (ret, ending, _) = run(10_000, slide(0.0, 0.001));
        assert_eq!((ret, ending), (0.0, None));
    }

    #[test]
    fn a_vibrating_handle_costs_and_then_ends_unsafely() {
        let mut s = score();
        let mut total = 0.0;
        let mut ending = None;
        for k in 0..3000 {
            let mut step = at(k, Point3::new(0.0, 0.0, WALL - 0.001), Vector3::zeros());
            // 40 Hz, 2 N: in the subject's 5–100 Hz band, RMS 1.41 N.
            step.haptic_force_world = Vector3::new(
                0.0,
                0.0,
                2.0 * (std::f64::consts::TAU * 40.0 * step.t).sin(),
            );
            let (terms, e) = s.step(&step);
            assert!(terms.vibration <= 0.0);
            total += terms.total();
            if e.is_some() {
                ending = e;
                break;
            }
        }
        assert_eq!(ending, Some(Ending::Unsafe));
        assert!(total < -10.0, "{total}");
    }

    #[test]
    fn a_hard_push_costs() {
        let (ret, _, _) = run(1000, |_| {
            (Point3::new(0.0, 0.0, WALL - 0.001), Vector3::x() * 20.0)
        });
        // 10 N beyond the free 10 N for 1 s at 0.2 per N·s.
        assert!((ret + 2.0).abs() < 1e-9, "{ret}");
    }

    #[test]
    fn the_circle_pays_the_error_reduced_and_fails_on_withdrawal() {
        let mut s = CircleScore::new(CircleRewards::default(), None);
        let inside = at(0, Point3::new(0.0, 0.0, -0.1), Vector3::zeros());
        assert_eq!(s.step(&inside, None).0.progress, 0.0);
        // The estimate's appearance pays nothing (v1's first draft paid 96 for it).
        assert_eq!(s.step(&inside, Some(0.05)).0.progress, 0.0);
        let (t, e) = s.step(&inside, Some(0.03));
        assert_eq!(e, None);
        assert!((t.progress - 20.0).abs() < 1e-9);
        // Up, then down: paid once, net (the return is the first error less the last).
        let up = s.step(&inside, Some(0.06)).0.progress;
        let down = s.step(&inside, Some(0.03)).0.progress;
        assert!((up + down).abs() < 1e-9 && up < 0.0);
        assert!(!s.succeeded());
        let (t, _) = s.step(&inside, None);
        assert!(
            (t.progress + 70.0).abs() < 1e-9,
            "a lost estimate counts as the cap"
        );
        s.step(&inside, Some(0.001));
        assert!(s.succeeded());
        let out = at(1, Point3::new(0.0, 0.0, 0.05), Vector3::zeros());
        let (t, e) = s.step(&out, Some(0.1));
        assert_eq!(e, Some(Ending::Withdrawn));
        assert_eq!(t.ending, -10.0);
    }

    /// The state the policy SB3's PPO learned with its defaults reached: tilted past 90° about
    /// the incision, the wrist below the skin and the tip above it, the shaft still through the
    /// trocar with a positive insertion depth (neither withdrawn nor a breakthrough).
    fn turned_over() -> TrueStep {
        let dir = Unit::new_normalize(Vector3::new(0.0, 1.0, 0.3));
        let mut s = at(
            0,
            Point3::origin() + dir.into_inner() * 0.3,
            Vector3::zeros(),
        );
        s.dir_world = dir;
        s.penetration = WALL - s.tip_world.z;
        s.wrist_above_skin = (s.tip_world - dir.into_inner() * L).z;
        s
    }

    #[test]
    fn an_instrument_turned_over_through_the_incision_ends_both_tasks_as_a_failure() {
        let s = turned_over();
        assert!(s.insertion_depth() > 0.0 && s.insertion_depth() < L);
        assert!(!withdrawn(&s) && s.wrist_above_skin < 0.0, "{s:?}");
        let (t, e) = score().step(&s);
        assert_eq!(e, Some(Ending::InsideBody));
        assert_eq!(t.ending, HapticRewards::default().failure);
        let mut c = CircleScore::new(CircleRewards::default(), None);
        let (t, e) = c.step(&s, Some(0.001));
        assert_eq!(e, Some(Ending::InsideBody));
        assert_eq!(t.ending, -10.0);
        // Just above the skin (tilted a little under 90°) it goes on.
        let mut upright = s;
        upright.wrist_above_skin = 1e-4;
        assert_eq!(score().step(&upright).1, None);
    }

    #[test]
    fn the_tip_reaching_the_tissue_ends_the_circle_as_a_failure() {
        // The tissue 0.12 m below the incision (along the skin's normal, +z).
        let tissue = Tissue {
            up: Vector3::z_axis(),
            depth: 0.12,
        };
        let mut c = CircleScore::new(CircleRewards::default(), Some(0.05)).with_tissue(tissue);
        let above = at(0, Point3::new(0.02, 0.0, -0.119), Vector3::zeros());
        assert_eq!(c.step(&above, Some(0.04)).1, None);
        let (t, e) = c.step(
            &at(1, Point3::new(0.02, 0.0, -0.12), Vector3::zeros()),
            Some(0.001),
        );
        assert_eq!(e, Some(Ending::Tissue));
        assert_eq!(t.ending, CircleRewards::default().failure);
        assert_eq!(Ending::Tissue.name(), "tissue");
        assert!(!Ending::Tissue.is_success());
        // The tissue moves with the incision (a breathing one): 1 cm lower, 1 cm deeper is fine.
        let mut moved = at(2, Point3::new(0.0, 0.0, -0.125), Vector3::zeros());
        moved.incision_world = Point3::new(0.0, 0.0, -0.01);
        let mut c = CircleScore::new(CircleRewards::default(), Some(0.05)).with_tissue(tissue);
        assert_eq!(c.step(&moved, Some(0.04)).1, None);
        // Without tissue (the -v1 task) the same depth goes on.
        let mut free = CircleScore::new(CircleRewards::default(), Some(0.05));
        let deep = at(3, Point3::new(0.0, 0.0, -0.2), Vector3::zeros());
        assert_eq!(free.step(&deep, Some(0.04)).1, None);
    }

    #[test]
    fn a_forfeiting_circle_pays_nothing_for_ending_early() {
        // The error came down from 50 to 3 mm; then the tip touches the tissue.
        let tissue = Tissue {
            up: Vector3::z_axis(),
            depth: 0.12,
        };
        let r = CircleRewards::default();
        let above = at(0, Point3::new(0.02, 0.0, -0.1), Vector3::zeros());
        let on = at(1, Point3::new(0.02, 0.0, -0.12), Vector3::zeros());
        let episode = |mut c: CircleScore| {
            let (a, _) = c.step(&above, Some(0.003));
            let (b, e) = c.step(&on, Some(0.003));
            assert_eq!(e, Some(Ending::Tissue));
            (a.total() + b.total(), c.error())
        };
        // Kept (-v1's rule): 47 mm of progress less the penalty, 37.
        let (kept, _) = episode(CircleScore::new(r, Some(0.05)).with_tissue(tissue));
        assert!((kept - (47.0 + r.failure)).abs() < 1e-9, "{kept}");
        // Forfeited: the first error less the cap, less the penalty: 50 - 100 - 10 = -60, the
        // same as an episode whose estimate never came down; and the error reported is the cap.
        let (lost, error) = episode(
            CircleScore::new(r, Some(0.05))
                .with_tissue(tissue)
                .forfeiting(),
        );
        assert!(
            (lost - (1000.0 * (0.05 - r.error_cap) + r.failure)).abs() < 1e-9,
            "{lost}"
        );
        assert_eq!(error, r.error_cap);
        // Ending at any error pays at most the failure's penalty less what the start had to go.
        for err in [0.0, 0.001, 0.05, 0.2] {
            let mut c = CircleScore::new(r, Some(0.05))
                .forfeiting()
                .with_tissue(tissue);
            let (a, _) = c.step(&above, Some(err));
            let (b, _) = c.step(&on, Some(err));
            assert!(a.total() + b.total() <= 1000.0 * (0.05 - r.error_cap) + r.failure + 1e-9);
        }
        // A failure the world decides (a diverged simulation) forfeits the same.
        let mut c = CircleScore::new(r, Some(0.05)).forfeiting();
        c.step(&above, Some(0.003));
        assert!((c.failure() - (1000.0 * (0.003 - r.error_cap) + r.failure)).abs() < 1e-9);
        assert_eq!(c.error(), r.error_cap);
        assert_eq!(CircleScore::new(r, Some(0.05)).failure(), r.failure);
        // An episode that does not end keeps its progress, forfeiting or not.
        let mut c = CircleScore::new(r, Some(0.05)).forfeiting();
        let (a, e) = c.step(&above, Some(0.003));
        assert_eq!(e, None);
        assert!((a.total() - 47.0).abs() < 1e-9);
    }
}
