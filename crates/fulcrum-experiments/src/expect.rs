//! Checking a scene's `[[expect]]` tables ([`fulcrum_sim::expect`]) on its run: an
//! [`ExpectObserver`] gathers each expectation's values over its window as the run goes, and
//! [`ExpectObserver::checks`] gives the verdicts once it ended.

use crate::stats::ErrorAccumulator;
pub use crate::summary::{Check, Status, show_value};
use crate::summary::{RunSummary, TaskWindow, world_value};
use fulcrum_sim::expect::{EstimateKind, Expectation, Quantity, Source, Statistic, Window};
use fulcrum_sim::fixtures::FixtureRenderer;
use fulcrum_sim::run::{Flow, Observer};
use fulcrum_sim::world::{StepReport, World};

/// Where a per-step expectation reads its values.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Probe {
    /// The fulcrum output at this index of the bank.
    Fulcrum(usize),
    /// The tip at this index of the bank's tips.
    Tip(usize),
    /// The fixture at this index: its true tip's penetration (`true`) or its estimate's.
    Fixture(usize, Quantity),
    /// A world quantity.
    World(Quantity),
    /// One value per run, from the summary.
    Run(Quantity),
}

/// Values of one probe over a window.
#[derive(Debug, Clone, Default)]
struct Gathered {
    acc: ErrorAccumulator,
    last: Option<f64>,
}

impl Gathered {
    fn push(&mut self, v: Option<f64>) {
        self.acc.push(v);
        if v.is_some() {
            self.last = v;
        }
    }

    fn statistic(&self, s: Statistic) -> Option<f64> {
        let st = self.acc.stats();
        if st.samples == 0 {
            return None;
        }
        Some(match s {
            Statistic::Mean => st.mean,
            Statistic::Rms => st.rms,
            Statistic::Max => st.max,
            Statistic::Final => self.last?,
        })
    }
}

#[derive(Debug, Clone)]
struct Tracked {
    expectation: Expectation,
    quantity: Quantity,
    window: Window,
    probe: Probe,
    relative: Option<Probe>,
    values: Gathered,
    relative_values: Gathered,
}

/// Gathers the values of a scene's expectations during its run (an [`Observer`]).
#[derive(Debug, Clone)]
pub struct ExpectObserver {
    window: TaskWindow,
    tracked: Vec<Tracked>,
}

impl ExpectObserver {
    /// An observer for `expectations` (validated with their scene) of a run of `world` whose
    /// summary window starts after step `summarise_from` (without a hand).
    pub fn new(expectations: &[Expectation], world: &World, summarise_from: u64) -> Self {
        let bank = world.estimators();
        let fulcrum: Vec<&str> = bank.fulcrum_labels().collect();
        let tips: Vec<&str> = bank.tip_labels().collect();
        let probe_of = |q: Quantity, label: Option<&str>| -> Option<Probe> {
            match q.source() {
                Source::Estimate(EstimateKind::Fulcrum) => fulcrum
                    .iter()
                    .position(|l| Some(*l) == label)
                    .map(Probe::Fulcrum),
                Source::Estimate(EstimateKind::Tip) => {
                    tips.iter().position(|l| Some(*l) == label).map(Probe::Tip)
                }
                Source::Estimate(EstimateKind::Fixture) => world
                    .fixtures()
                    .iter()
                    .position(|f| Some(f.name()) == label)
                    .map(|k| Probe::Fixture(k, q)),
                Source::World => Some(Probe::World(q)),
                Source::Run => Some(Probe::Run(q)),
            }
        };
        let tracked = expectations
            .iter()
            .filter_map(|e| {
                // The scene validated every table: an unknown quantity or label cannot be here.
                let quantity = e.parsed_quantity()?;
                let probe = probe_of(quantity, e.estimator.as_deref())?;
                let relative = match &e.relative_to {
                    Some(r) => Some(probe_of(quantity, Some(r))?),
                    None => None,
                };
                Some(Tracked {
                    expectation: e.clone(),
                    quantity,
                    window: e.window(),
                    probe,
                    relative,
                    values: Gathered::default(),
                    relative_values: Gathered::default(),
                })
            })
            .collect();
        Self {
            window: TaskWindow::of(world, summarise_from),
            tracked,
        }
    }

    /// The verdicts, once the run ended with `summary`.
    pub fn checks(&self, summary: &RunSummary) -> Vec<Check> {
        self.tracked.iter().map(|t| check(t, summary)).collect()
    }
}

fn check(t: &Tracked, summary: &RunSummary) -> Check {
    let e = &t.expectation;
    let (value, note) = match t.probe {
        Probe::Run(q) => run_value(q, summary),
        _ => match t.values.statistic(e.statistic) {
            None if t.values.acc.stats().missing == 0 => (
                None,
                Some(format!(
                    "the window holds no step of the run (0 to {} s)",
                    summary.simulated
                )),
            ),
            None => (
                None,
                Some(format!(
                    "{} gave no value in the window",
                    e.estimator.as_deref().unwrap_or("the world")
                )),
            ),
            Some(v) => match (&e.relative_to, t.relative_values.statistic(e.statistic)) {
                (None, _) => (Some(v), None),
                (Some(r), None) => (None, Some(format!("{r} gave no value in the window"))),
                (Some(r), Some(d)) if !(d.abs() > 0.0) || !(v / d).is_finite() => (
                    None,
                    Some(format!("{r}'s value is {d}: the ratio is undefined")),
                ),
                (Some(_), Some(d)) => (Some(v / d), None),
            },
        },
    };
    let margin = value.and_then(|v| {
        let below = e.below.map(|b| b - v);
        let above = e.above.map(|a| v - a);
        match (below, above) {
            (Some(b), Some(a)) => Some(b.min(a)),
            (b, a) => b.or(a),
        }
    });
    let status = match (value, margin) {
        (None, _) => Status::NoValue,
        (Some(_), Some(m)) if !(m > 0.0) => Status::Fail,
        _ => Status::Pass,
    };
    Check {
        expectation: e.clone(),
        quantity: t.quantity,
        id: e.id(),
        value,
        margin,
        status,
        note,
    }
}

/// A run's own scalar.
fn run_value(q: Quantity, s: &RunSummary) -> (Option<f64>, Option<String>) {
    match q {
        Quantity::StopDistance => match s.hand.as_ref().and_then(|h| h.slide_distance) {
            Some(d) => (Some(d), None),
            None => (None, Some("the hand never started its slide".into())),
        },
        Quantity::StopTime => (
            Some(
                s.hand
                    .as_ref()
                    .and_then(|h| h.stop_time)
                    .unwrap_or(s.simulated),
            ),
            None,
        ),
        Quantity::InvalidSamples => (Some(s.invalid_samples as f64), None),
        _ => (None, Some("not a run quantity".into())),
    }
}

/// A fixture's value of quantity `q` on the last step (`None`: none this step).
pub fn fixture_value(f: &FixtureRenderer, q: Quantity) -> Option<f64> {
    let r = f.report();
    match q {
        Quantity::FixturePenetrationTrue => Some(r.true_penetration).filter(|v| v.is_finite()),
        Quantity::FixturePenetrationEstimated => r.estimated_penetration,
        Quantity::FixtureContactForce => f.instrument_contact().map(|c| c.force_world.norm()),
        _ => None,
    }
}

fn probe_value(p: Probe, r: &StepReport, world: &World) -> Option<f64> {
    let bank = world.estimators();
    match p {
        Probe::Fulcrum(k) => bank.outputs()[k]
            .fulcrum_world
            .map(|f| (f - r.truth.incision_world).norm()),
        Probe::Tip(k) => bank
            .tips()
            .nth(k)
            .and_then(|(_, t)| t)
            .map(|t| (t - r.truth.tip_world).norm()),
        Probe::Fixture(k, q) => world.fixtures().get(k).and_then(|f| fixture_value(f, q)),
        Probe::World(q) => world_value(q, r),
        Probe::Run(_) => None,
    }
}

impl<E> Observer<E> for ExpectObserver {
    fn step(&mut self, r: &StepReport, world: &World) -> Result<Flow, E> {
        let summary_window = self.window.contains(r);
        for t in &mut self.tracked {
            if matches!(t.probe, Probe::Run(_)) {
                continue;
            }
            let inside = match t.window {
                Window::Summary => summary_window,
                Window::Times { after, before } => r.t > after && r.t <= before,
            };
            if !inside {
                continue;
            }
            t.values.push(probe_value(t.probe, r, world));
            if let Some(p) = t.relative {
                t.relative_values.push(probe_value(p, r, world));
            }
        }
        Ok(Flow::Continue)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_shown_in_their_display_unit_with_four_significant_digits() {
        assert_eq!(
            show_value(0.000219123, Quantity::FulcrumError, false),
            "0.2191 mm"
        );
        assert_eq!(
            show_value(0.3614, Quantity::StopDistance, false),
            "361.4 mm"
        );
        assert_eq!(show_value(4.605, Quantity::BodyWallForce, false), "4.605 N");
        assert_eq!(show_value(0.17234, Quantity::FulcrumError, true), "0.1723×");
        assert_eq!(show_value(3.0, Quantity::InvalidSamples, false), "3");
        assert_eq!(
            show_value(-0.0005, Quantity::WallPenetrationTrue, false),
            "-0.5 mm"
        );
        assert_eq!(show_value(1.0, Quantity::StopTime, false), "1 s");
    }
}
