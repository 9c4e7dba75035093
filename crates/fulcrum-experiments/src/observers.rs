//! Observers of a scene run ([`fulcrum_sim::run::Observer`]): the per-step CSV, the hand's
//! recording, the summary statistics with the slide tracker. The rerun recording is
//! `fulcrum_record::RrdRecorder`'s own observer.

use crate::ExperimentError;
use crate::expect::fixture_value;
use crate::stats::ErrorAccumulator;
use crate::summary::{HandOutcome, RunSummary, SummaryRow, WORLD_QUANTITIES};
pub use crate::summary::{TaskWindow, at_wall, world_value};
use crate::trace::{MEASUREMENT_COLUMNS, RowWriter, xyz};
use crate::writers::{Column, Columns, RowSink};
use fulcrum_sim::agent::HandPhase;
use fulcrum_sim::expect::Quantity;
use fulcrum_sim::run::{Flow, Observer, RunOutcome, StopCause};
use fulcrum_sim::world::{StepReport, World};
use nalgebra::{Point3, Unit, Vector3};
use std::path::Path;

/// Distance the true tip travelled over the wall, in the wall's plane: a scripted hand's from
/// its slide's start ([`SlideTracker::update`]); a hand driven from outside (live, replayed
/// live) from the first step the tip is at the wall, over the steps it is
/// ([`SlideTracker::update_at_wall`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SlideTracker {
    normal: Unit<Vector3<f64>>,
    start: Option<Point3<f64>>,
    distance: Option<f64>,
}

impl SlideTracker {
    /// A tracker for a wall of normal `normal`.
    pub fn new(normal: Unit<Vector3<f64>>) -> Self {
        Self {
            normal,
            start: None,
            distance: None,
        }
    }

    /// Feeds one step; returns the distance while sliding.
    pub fn update(&mut self, phase: HandPhase, tip_world: &Point3<f64>) -> Option<f64> {
        if phase != HandPhase::Slide {
            return None;
        }
        let start = *self.start.get_or_insert(*tip_world);
        let d = tip_world - start;
        let in_plane = d - self.normal.into_inner() * d.dot(&self.normal);
        let distance = in_plane.norm();
        self.distance = Some(distance);
        Some(distance)
    }

    /// Feeds one step of a hand driven from outside: `at_wall` when the true tip is in the wall
    /// or the wall pushes back (its tip estimate in it). Returns the distance on such steps.
    pub fn update_at_wall(&mut self, at_wall: bool, tip_world: &Point3<f64>) -> Option<f64> {
        if !at_wall {
            return None;
        }
        // The same measure as a slide's, from the first touch.
        self.update(HandPhase::Slide, tip_world)
    }

    /// The last distance (`None` if the slide never started).
    pub fn distance(&self) -> Option<f64> {
        self.distance
    }
}

/// The per-step columns of a run: measurement, truth, controller, hand, wall, every estimate
/// (the header of `<scene>.csv`).
pub fn step_header(world: &World) -> Vec<String> {
    let mut header: Vec<String> = MEASUREMENT_COLUMNS.iter().map(|s| s.to_string()).collect();
    for c in ["true_p", "true_tip", "true_f", "target", "wall_force"] {
        header.extend(xyz(c));
    }
    header.extend(["wall_deflection", "insertion_depth", "inserted"].map(String::from));
    header.extend(["tau_0", "tau_1", "tau_2"].map(String::from));
    if world.has_hand() {
        header.extend(xyz("hand_force"));
        header.push("hand_phase".into());
    }
    if world.virtual_wall().is_some() {
        header.extend(["penetration_true", "penetration_estimated"].map(String::from));
        header.extend(xyz("haptic_force"));
    }
    let bank = world.estimators();
    bank.fulcrum_labels().for_each(|l| header.extend(xyz(l)));
    bank.tip_labels()
        .for_each(|l| header.extend(xyz(&format!("tip_{l}"))));
    // The fixtures' columns come last: a scene without them has today's columns, and adding one
    // moves none.
    for f in world.fixtures() {
        let name = f.name();
        header.push(format!("fixture_{name}_penetration_true"));
        header.push(format!("fixture_{name}_penetration_estimated"));
        header.extend(xyz(&format!("fixture_{name}_haptic_force")));
        if f.has_collider() {
            header.push(format!("fixture_{name}_contact_penetration"));
            header.extend(xyz(&format!("fixture_{name}_contact_force")));
        }
    }
    header
}

/// One step's fields in [`step_header`] order.
pub fn write_step(w: &mut impl RowSink, r: &StepReport, world: &World) {
    w.number(r.t);
    r.sample.p_world.iter().for_each(|v| w.number(*v));
    r.sample.dir_world.iter().for_each(|v| w.number(*v));
    w.point(Some(&r.truth.wrist_world));
    w.point(Some(&r.truth.tip_world));
    w.point(Some(&r.truth.incision_world));
    w.point(r.target_world.as_ref());
    r.body_wall_force_world.iter().for_each(|v| w.number(*v));
    w.number(r.body_wall_deflection);
    w.number(r.insertion_depth);
    w.number(if r.inserted { 1.0 } else { 0.0 });
    r.torques.iter().for_each(|v| w.number(*v));
    if let Some(h) = &r.hand {
        h.force_world.iter().for_each(|v| w.number(*v));
        w.text(h.phase.name());
    }
    if let Some(wall) = &r.wall {
        w.number(wall.true_penetration);
        w.number(wall.estimated_penetration.unwrap_or(f64::NAN));
        wall.haptic_force_world.iter().for_each(|v| w.number(*v));
    }
    for o in world.estimators().outputs() {
        w.point(o.fulcrum_world.as_ref());
    }
    for (_, tip) in world.estimators().tips() {
        w.point(tip.as_ref());
    }
    for f in world.fixtures() {
        let r = f.report();
        w.number(r.true_penetration);
        w.number(r.estimated_penetration.unwrap_or(f64::NAN));
        r.haptic_force_world.iter().for_each(|v| w.number(*v));
        if f.has_collider() {
            let c = f.instrument_contact();
            w.number(c.map_or(f64::NAN, |c| c.penetration));
            (0..3).for_each(|i| w.number(c.map_or(0.0, |c| c.force_world[i])));
        }
    }
}

/// A fixture's quantities, in its summary rows' order.
const FIXTURE_QUANTITIES: [Quantity; 3] = [
    Quantity::FixturePenetrationTrue,
    Quantity::FixturePenetrationEstimated,
    Quantity::FixtureContactForce,
];

/// The per-step CSV of a run (`<scene>.csv`): measurement, truth, controller, hand, wall, every
/// estimate; flushed at the end of the run, however it ends.
pub struct StepCsv {
    writer: RowWriter,
}

impl StepCsv {
    /// Creates `path` with the header for `world`.
    pub fn create(path: &Path, world: &World) -> Result<Self, ExperimentError> {
        Ok(Self {
            writer: RowWriter::create(path, &step_header(world))?,
        })
    }
}

impl Observer<ExperimentError> for StepCsv {
    fn step(&mut self, report: &StepReport, world: &World) -> Result<Flow, ExperimentError> {
        write_step(&mut self.writer, report, world);
        self.writer.end_row()?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _outcome: &RunOutcome, _world: &World) -> Result<(), ExperimentError> {
        self.writer.flush()
    }
}

/// The per-step columns of a run in memory, the same values as [`StepCsv`] writes (the CSV's
/// numbers are shortest round-trip text, so they parse back to these bits exactly).
#[derive(Debug, Clone, PartialEq)]
pub struct StepColumns {
    columns: Columns,
}

impl StepColumns {
    /// Empty columns with the header for `world`.
    pub fn new(world: &World) -> Self {
        Self {
            columns: Columns::new(step_header(world)),
        }
    }

    /// Bytes the columns of `steps` steps take (8 per value; a text column's short names as
    /// much again), or `None` beyond what an address can count.
    pub fn bytes_for(&self, steps: u64) -> Option<usize> {
        usize::try_from(steps)
            .ok()?
            .checked_mul(self.columns.width())?
            .checked_mul(8)
    }

    /// The column names and the columns, in [`step_header`] order.
    pub fn into_columns(self) -> Vec<(String, Column)> {
        self.columns.into_columns()
    }

    /// Appends one step.
    pub fn push(&mut self, report: &StepReport, world: &World) {
        self.columns.begin_row();
        write_step(&mut self.columns, report, world);
        self.columns.end_row();
    }
}

impl<E> Observer<E> for StepColumns {
    fn start(&mut self, _world: &World, planned_steps: u64) -> Result<(), E> {
        // At most a million rows reserved ahead (a long run grows as it goes).
        self.columns.reserve(planned_steps.min(1_000_000) as usize);
        Ok(())
    }

    fn step(&mut self, report: &StepReport, world: &World) -> Result<Flow, E> {
        self.push(report, world);
        Ok(Flow::Continue)
    }
}

/// The passivity observer on a live hand's coupling, per step (`<scene>-coupling.csv`): the power
/// from the device into the simulation, the observed energy (negative: the coupling active) and
/// what the passivity controller dissipated (see `fulcrum_sim::agent::live::Passivity`).
pub struct CouplingCsv {
    writer: RowWriter,
}

impl CouplingCsv {
    /// Creates `path`.
    pub fn create(path: &Path) -> Result<Self, ExperimentError> {
        Ok(Self {
            writer: RowWriter::create(path, &["t", "power_w", "energy_j", "dissipated_j"])?,
        })
    }
}

impl Observer<ExperimentError> for CouplingCsv {
    fn step(&mut self, r: &StepReport, world: &World) -> Result<Flow, ExperimentError> {
        if let Some(c) = world.coupling_step() {
            let w = &mut self.writer;
            w.number(r.t);
            w.number(c.power_w);
            w.number(c.energy_j);
            w.number(c.dissipated_j);
            w.end_row()?;
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _outcome: &RunOutcome, _world: &World) -> Result<(), ExperimentError> {
        self.writer.flush()
    }
}

/// The hand's force per step (`<scene>-hand.csv`), which a replayed hand reproduces exactly.
pub struct HandCsv {
    writer: RowWriter,
    rows: u64,
}

impl HandCsv {
    /// Creates `path`.
    pub fn create(path: &Path) -> Result<Self, ExperimentError> {
        Ok(Self {
            writer: RowWriter::create(path, &["t", "force_x", "force_y", "force_z", "phase"])?,
            rows: 0,
        })
    }
}

impl Observer<ExperimentError> for HandCsv {
    fn step(&mut self, r: &StepReport, world: &World) -> Result<Flow, ExperimentError> {
        if let Some(h) = &r.hand
            && h.stop.is_none()
        {
            let w = &mut self.writer;
            // The time the force starts to act: exactly the world's `step · dt`.
            w.number((r.step - 1) as f64 * world.dt());
            h.force_world.iter().for_each(|v| w.number(*v));
            w.text(h.phase.name());
            w.end_row()?;
            self.rows += 1;
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, outcome: &RunOutcome, world: &World) -> Result<(), ExperimentError> {
        // A run cut short (an interrupt) ends with a row of phase `end` at the step it did not
        // run: its replay stops there too, byte for byte. (A hand that let go needs none: its
        // replay lets go on the same step when the rows run out.)
        if self.rows > 0 && matches!(outcome.stop, StopCause::Interrupted | StopCause::Observer) {
            let w = &mut self.writer;
            w.number(outcome.steps as f64 * world.dt());
            (0..3).for_each(|_| w.number(0.0));
            w.text(fulcrum_sim::agent::END_PHASE);
            w.end_row()?;
        }
        self.writer.flush()
    }
}

/// The summary statistics of a run: fulcrum and tip errors per estimator and the world's own
/// quantities, over the second half of the run (after convergence) or, with a hand, the steps
/// of its task; the distance slid over the wall.
pub struct SummaryObserver {
    window: TaskWindow,
    fulcrum: Vec<ErrorAccumulator>,
    tips: Vec<ErrorAccumulator>,
    world: [ErrorAccumulator; 6],
    /// Per fixture: the true tip's penetration, the rendered estimate's, the contact force on
    /// the true instrument.
    fixtures: Vec<[ErrorAccumulator; 3]>,
    slide: Option<SlideTracker>,
}

impl SummaryObserver {
    /// Statistics of `world`'s run after step `summarise_from` (without a hand).
    pub fn new(world: &World, summarise_from: u64) -> Self {
        let bank = world.estimators();
        Self {
            window: TaskWindow::of(world, summarise_from),
            fulcrum: vec![ErrorAccumulator::default(); bank.fulcrum_labels().count()],
            tips: vec![ErrorAccumulator::default(); bank.tip_labels().count()],
            world: Default::default(),
            fixtures: vec![Default::default(); world.fixtures().len()],
            slide: world
                .virtual_wall()
                .map(|w| SlideTracker::new(w.normal_world)),
        }
    }

    /// The run's summary, after it ended with `outcome`.
    pub fn summary(&self, scene: &str, outcome: &RunOutcome, world: &World) -> RunSummary {
        let row = |acc: &ErrorAccumulator, quantity: &str, estimator: &str| {
            let s = acc.stats();
            SummaryRow {
                scene: scene.into(),
                quantity: quantity.into(),
                estimator: estimator.into(),
                mean: s.mean,
                rms: s.rms,
                max: s.max,
                samples: s.samples,
            }
        };
        let bank = world.estimators();
        let mut rows = Vec::new();
        // A quantity with no sample (an estimator that never produced an estimate in the
        // window) has no row: a summary never reports NaN as a result.
        for (l, a) in bank.fulcrum_labels().zip(&self.fulcrum) {
            if a.stats().samples > 0 {
                rows.push(row(a, Quantity::FulcrumError.name(), l));
            }
        }
        for (l, a) in bank.tip_labels().zip(&self.tips) {
            if a.stats().samples > 0 {
                rows.push(row(a, Quantity::TipError.name(), l));
            }
        }
        for (q, a) in WORLD_QUANTITIES.iter().zip(&self.world) {
            if a.stats().samples > 0 {
                rows.push(row(a, q.name(), "-"));
            }
        }
        // A fixture's rows name it in the estimator column.
        for (f, accs) in world.fixtures().iter().zip(&self.fixtures) {
            for (q, a) in FIXTURE_QUANTITIES.iter().zip(accs) {
                if a.stats().samples > 0 {
                    rows.push(row(a, q.name(), f.name()));
                }
            }
        }
        let hand = world.has_hand().then(|| {
            let stop = outcome.hand_stop();
            HandOutcome {
                stop: stop.map(|(r, _)| r),
                stop_time: stop.map(|(_, t)| t),
                slide_distance: self.slide.as_ref().and_then(SlideTracker::distance),
                live: world.live_stats(),
            }
        });
        RunSummary {
            scene: scene.into(),
            steps: outcome.steps,
            simulated: outcome.simulated,
            wall_clock: outcome.wall_clock,
            invalid_samples: bank.stats().invalid,
            window: self.window.kind(),
            rows,
            hand,
            instrument_out: match outcome.stop {
                StopCause::InstrumentOut {
                    t, insertion_depth, ..
                } => Some((t, insertion_depth)),
                _ => None,
            },
            inside_body: match outcome.stop {
                StopCause::InsideBody {
                    t,
                    wrist_above_skin,
                    ..
                } => Some((t, wrist_above_skin)),
                _ => None,
            },
            cut_short: matches!(outcome.stop, StopCause::Interrupted | StopCause::Observer),
            checks: Vec::new(),
            unchecked: None,
            realtime: outcome.realtime,
        }
    }
}

impl<E> Observer<E> for SummaryObserver {
    fn step(&mut self, r: &StepReport, world: &World) -> Result<Flow, E> {
        if self.window.contains(r) {
            for (a, o) in self.fulcrum.iter_mut().zip(world.estimators().outputs()) {
                if let Some(f) = o.fulcrum_world {
                    a.push(Some((f - r.truth.incision_world).norm()));
                }
            }
            for (a, (_, tip)) in self.tips.iter_mut().zip(world.estimators().tips()) {
                if let Some(t) = tip {
                    a.push(Some((t - r.truth.tip_world).norm()));
                }
            }
            for (a, q) in self.world.iter_mut().zip(WORLD_QUANTITIES) {
                a.push(world_value(q, r));
            }
            for (accs, f) in self.fixtures.iter_mut().zip(world.fixtures()) {
                for (a, q) in accs.iter_mut().zip(FIXTURE_QUANTITIES) {
                    a.push(fixture_value(f, q));
                }
            }
        }
        if let (Some(t), Some(h)) = (self.slide.as_mut(), &r.hand) {
            if h.phase == HandPhase::External {
                t.update_at_wall(at_wall(r), &r.truth.tip_world);
            } else {
                t.update(h.phase, &r.truth.tip_world);
            }
        }
        Ok(Flow::Continue)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slide_distance_is_measured_in_the_wall_plane_from_the_slide_start() {
        let mut t = SlideTracker::new(Vector3::z_axis());
        assert_eq!(
            t.update(HandPhase::Settle, &Point3::new(0.0, 0.0, -0.07)),
            None
        );
        assert_eq!(
            t.update(HandPhase::Slide, &Point3::new(0.0, 0.01, -0.075)),
            Some(0.0)
        );
        // 3-4-5 in the plane; the height change does not count.
        let d = t.update(HandPhase::Slide, &Point3::new(0.03, 0.05, -0.08));
        assert!((d.expect("sliding") - 0.05).abs() < 1e-12);
        assert_eq!(t.distance(), d);
    }

    #[test]
    fn a_hand_from_outside_slides_from_its_first_touch_over_the_steps_at_the_wall() {
        let mut t = SlideTracker::new(Vector3::z_axis());
        // Moving above the wall counts for nothing, and starts nothing.
        assert_eq!(t.update_at_wall(false, &Point3::new(0.5, 0.0, 0.0)), None);
        assert_eq!(t.distance(), None);
        assert_eq!(
            t.update_at_wall(true, &Point3::new(0.0, 0.0, -0.075)),
            Some(0.0)
        );
        let d = t.update_at_wall(true, &Point3::new(0.03, 0.04, -0.076));
        assert!((d.expect("at the wall") - 0.05).abs() < 1e-12);
        // Lifted off and carried away: the distance stays where the tip left the wall.
        assert_eq!(t.update_at_wall(false, &Point3::new(1.0, 1.0, 0.0)), None);
        assert_eq!(t.distance(), d);
    }
}
