//! What a scene run reports: its summary (rows per quantity and estimator, the hand's outcome),
//! the checks of its `[[expect]]` tables, and which steps a summary covers. Filled by
//! [`crate::observers::SummaryObserver`] and [`crate::expect::ExpectObserver`], written by
//! [`crate::scene_run`], read by `fulcrum test` ([`crate::scenario_checks`]).

use fulcrum_sim::agent::{HandPhase, LiveStats, StopReason};
use fulcrum_sim::expect::{Expectation, Quantity};
use fulcrum_sim::world::{StepReport, World};
use serde::{Deserialize, Serialize};

/// One row of a run's summary: a quantity for one estimator (or `-`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// The scene's name.
    pub scene: String,
    /// `fulcrum_error_m`, `tip_error_m`, `body_wall_force_n`, `body_wall_deflection_m`,
    /// `wrist_tracking_error_m`, `wall_penetration_true_m`, `wall_penetration_estimated_m`
    /// (signed: positive inside the wall), `hand_force_n`.
    pub quantity: String,
    /// Estimator or tip label, `-` for the world's own quantities.
    pub estimator: String,
    /// Mean over the summarised steps.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
    /// Largest value.
    pub max: f64,
    /// Steps summarised.
    pub samples: u64,
}

impl SummaryRow {
    /// The summary CSV's header: the field names, in order.
    pub const HEADER: &'static [&'static str] = &[
        "scene",
        "quantity",
        "estimator",
        "mean",
        "rms",
        "max",
        "samples",
    ];
}

/// How the hand's task ended.
#[derive(Debug, Clone, PartialEq)]
pub struct HandOutcome {
    /// Why the hand let go (`None`: the run reached its duration first).
    pub stop: Option<StopReason>,
    /// When, s.
    pub stop_time: Option<f64>,
    /// Distance the true tip travelled over the wall, in its plane, m: a scripted hand's from
    /// its slide's start; a live (or replayed live) hand's from its first touch of the wall,
    /// over the steps at it ([`crate::observers::SlideTracker`]).
    pub slide_distance: Option<f64>,
    /// What a live stream delivered and dropped.
    pub live: Option<LiveStats>,
}

/// The steps a run's summary rows cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SummaryWindow {
    /// The second half of the run (after convergence).
    SecondHalf,
    /// A scripted hand's task: its slide, after its warm-up (the estimates converged in it).
    HandTask,
    /// A hand driven from outside (live, replayed): from the first step its tip is at the
    /// wall. Whether the estimates have converged by then is the person's doing (a warm-up of
    /// pivots before the wall), not the window's.
    FromFirstTouch,
    /// A hand driven from outside in a scene without a virtual wall: every step.
    EveryStep,
}

/// What a scene run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Scene name.
    pub scene: String,
    /// Steps run.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated: f64,
    /// Wall-clock time of the loop, s.
    pub wall_clock: f64,
    /// Samples lost (dropouts) and skipped by the estimators.
    pub invalid_samples: u64,
    /// What the summary rows cover.
    pub window: SummaryWindow,
    /// The summary rows (second half of the run, after convergence; with a hand, the steps
    /// of its task: sliding, or a replayed or live hand's from its first touch of the wall).
    pub rows: Vec<SummaryRow>,
    /// The hand's outcome, for scenes with one.
    pub hand: Option<HandOutcome>,
    /// The run ended because the instrument left the body (no re-insertion allowed): when, s,
    /// and the signed insertion depth then, m (≤ 0: the tip above the incision).
    pub instrument_out: Option<(f64, f64)>,
    /// The run ended because the wrist entered the body (the instrument turned over through
    /// the incision): when, s, and the wrist's height above the skin then, m (≤ 0).
    pub inside_body: Option<(f64, f64)>,
    /// The run ended before its end (an interrupt, an observer asking): its expectations are
    /// not checked.
    pub cut_short: bool,
    /// The scene's expectations, checked (empty without `[[expect]]`, or when they were not
    /// checked: see `unchecked`).
    pub checks: Vec<Check>,
    /// Why the scene's expectations were not checked: the run was cut short, or `--duration`
    /// made it another run than the one they were written for.
    pub unchecked: Option<Unchecked>,
    /// How a run paced to the wall clock kept its period (`--realtime`).
    pub realtime: Option<fulcrum_sim::run::RealtimeStats>,
}

/// Why a scene's expectations were not checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unchecked {
    /// The run was cut short (an interrupt, an observer asking).
    CutShort,
    /// `--duration` made it another run than the one they were written for.
    DurationChanged,
}

impl std::fmt::Display for Unchecked {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::CutShort => "the run was cut short",
            Self::DurationChanged => {
                "--duration made it another run than the one they were written for"
            }
        })
    }
}

impl RunSummary {
    /// Simulated seconds per wall-clock second.
    pub fn real_time_factor(&self) -> f64 {
        self.simulated / self.wall_clock
    }

    /// The expectations that did not pass.
    pub fn failed_checks(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| !c.passed())
    }

    /// The row of `quantity` for `estimator`.
    pub fn row(&self, quantity: &str, estimator: &str) -> Option<&SummaryRow> {
        self.rows
            .iter()
            .find(|r| r.quantity == quantity && r.estimator == estimator)
    }
}

/// The verdict of one expectation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Within its bounds.
    Pass,
    /// Outside them.
    Fail,
    /// No value to check (e.g. an estimator that gave no estimate in the window): a failure.
    NoValue,
}

impl Status {
    /// `pass`, `FAIL`, `NO VALUE`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::Fail => "FAIL",
            Self::NoValue => "NO VALUE",
        }
    }
}

/// One expectation, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// The expectation as written.
    pub expectation: Expectation,
    /// Its quantity.
    pub quantity: Quantity,
    /// Its name in reports and baselines ([`Expectation::id`]).
    pub id: String,
    /// The value, SI (a ratio with `relative_to`); `None` when there was nothing to check.
    pub value: Option<f64>,
    /// How far inside the bounds, in the value's unit (negative: outside; `None` without a
    /// value or without bounds).
    pub margin: Option<f64>,
    /// The verdict.
    pub status: Status,
    /// Why there is no value.
    pub note: Option<String>,
}

impl Check {
    /// Did it pass?
    pub fn passed(&self) -> bool {
        self.status == Status::Pass
    }

    /// Is the value a ratio (`relative_to`)?
    pub fn is_ratio(&self) -> bool {
        self.expectation.relative_to.is_some()
    }

    /// A value of this check in its display unit (mm for m, N, s, × for ratios).
    pub fn show(&self, v: f64) -> String {
        show_value(v, self.quantity, self.is_ratio())
    }

    /// The bounds in the display unit.
    pub fn bound_shown(&self) -> String {
        let e = &self.expectation;
        match (e.above, e.below) {
            (Some(a), Some(b)) => format!("in ({}, {})", self.show(a), self.show(b)),
            (None, Some(b)) => format!("< {}", self.show(b)),
            (Some(a), None) => format!("> {}", self.show(a)),
            (None, None) => "none".into(),
        }
    }

    /// One line: `mean fulcrum_error_m of ekf = 0.219 mm, must be < 0.5 mm (margin 0.281 mm)`.
    pub fn message(&self) -> String {
        match self.value {
            None => format!(
                "{}: no value ({})",
                self.id,
                self.note.as_deref().unwrap_or("nothing in the window")
            ),
            Some(v) => {
                let mut s = format!("{} = {}", self.id, self.show(v));
                if self.expectation.below.is_some() || self.expectation.above.is_some() {
                    s.push_str(&format!(", must be {}", self.bound_shown()));
                }
                if let Some(m) = self.margin {
                    s.push_str(&format!(" (margin {})", self.show(m)));
                }
                s
            }
        }
    }
}

/// `v` in the display unit of `quantity`: mm for lengths, N, s, a count, or `0.17×` for a ratio.
pub fn show_value(v: f64, quantity: Quantity, ratio: bool) -> String {
    if ratio {
        return format!("{}×", significant(v));
    }
    match quantity.unit() {
        "m" => format!("{} mm", significant(v * 1e3)),
        "" => format!("{v}"),
        unit => format!("{} {unit}", significant(v)),
    }
}

/// Four significant digits, without trailing zeros (`0.2191`, `12.5`, `3.1e-5`).
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&magnitude) {
        return format!("{v:.3e}");
    }
    let decimals = (3 - magnitude).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The world's own summary quantities, in [`crate::observers::SummaryObserver`]'s order.
pub(crate) const WORLD_QUANTITIES: [Quantity; 6] = [
    Quantity::BodyWallForce,
    Quantity::BodyWallDeflection,
    Quantity::WristTrackingError,
    Quantity::WallPenetrationTrue,
    Quantity::WallPenetrationEstimated,
    Quantity::HandForce,
];

/// One step's value of a world quantity (`None`: the scene has no such part, or the quantity is
/// not the world's).
pub fn world_value(q: Quantity, r: &StepReport) -> Option<f64> {
    match q {
        Quantity::BodyWallForce => Some(r.body_wall_force_world.norm()),
        Quantity::BodyWallDeflection => Some(r.body_wall_deflection),
        Quantity::WristTrackingError => r.target_world.map(|t| (t - r.truth.wrist_world).norm()),
        Quantity::WallPenetrationTrue => r.wall.map(|w| w.true_penetration),
        Quantity::WallPenetrationEstimated => r.wall.and_then(|w| w.estimated_penetration),
        Quantity::HandForce => r.hand.map(|h| h.force_world.norm()),
        _ => None,
    }
}

/// The steps a run's summary covers, step by step: with a hand, the steps of its task (a
/// scripted hand's slide; a hand driven from outside — live, replayed — from the first step its
/// tip is at the wall on, or every step in a scene without a wall); without one, the steps after
/// `summarise_from` (the second half: after convergence).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskWindow {
    summarise_from: u64,
    touched: bool,
    /// Driven from outside: a live hand from the start, a replay once a step of it says so.
    external: bool,
    has_hand: bool,
    has_wall: bool,
}

impl TaskWindow {
    /// The window of `world`'s run, summarised after step `summarise_from` when it has no hand.
    /// A live hand's runs from the first touch even when no step of the person's ran.
    pub fn of(world: &World, summarise_from: u64) -> Self {
        Self {
            summarise_from,
            touched: false,
            external: world.live_stats().is_some(),
            has_hand: world.has_hand(),
            has_wall: world.virtual_wall().is_some(),
        }
    }

    /// What the window covered (after the run: a replay is known from its steps).
    pub fn kind(&self) -> SummaryWindow {
        match (self.external, self.has_wall, self.has_hand) {
            (true, true, _) => SummaryWindow::FromFirstTouch,
            (true, false, _) => SummaryWindow::EveryStep,
            (false, _, true) => SummaryWindow::HandTask,
            (false, _, false) => SummaryWindow::SecondHalf,
        }
    }

    /// Is this step (the next of the run) in the window?
    pub fn contains(&mut self, r: &StepReport) -> bool {
        match &r.hand {
            Some(h) if h.phase == HandPhase::External => {
                self.external = true;
                self.touched |= r.wall.is_none() || at_wall(r);
                self.touched
            }
            Some(h) => h.phase == HandPhase::Slide,
            None => r.step > self.summarise_from,
        }
    }
}

/// Is the tip at the virtual wall after this step: the true tip in it, or the wall pushing back
/// (its tip estimate in it)?
pub fn at_wall(r: &StepReport) -> bool {
    r.wall.is_some_and(|w| {
        w.true_penetration > 0.0 || w.estimated_penetration.is_some_and(|e| e > 0.0)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_header_is_the_rows_field_names() {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(SummaryRow {
            scene: "s".into(),
            quantity: "q".into(),
            estimator: "-".into(),
            mean: 0.0,
            rms: 0.0,
            max: 0.0,
            samples: 0,
        })
        .expect("serialises");
        let text = String::from_utf8(w.into_inner().expect("bytes")).expect("utf-8");
        assert_eq!(
            text.lines().next(),
            Some(SummaryRow::HEADER.join(",").as_str())
        );
    }
}
