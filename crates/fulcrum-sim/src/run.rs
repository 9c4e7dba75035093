//! The one driver: [`Runner::run`] is the loop over [`World::step`] (the end rules of a step are
//! [`StopCause::diverged`] and [`StopCause::after_step`]; the Gymnasium task, which steps its
//! world an env step at a time, scores the same predicates, and its warm start checks only a
//! divergence and the subject's stop). It owns when a run
//! stops (its duration, the hand letting go, an interrupt, an observer asking) and the end of
//! the run, where every observer is finished (files flushed, recordings closed) whatever ended
//! it — an error included.
//!
//! A step where the instrument has left the body ends the run with [`StopCause::InstrumentOut`]
//! (after the observers saw it) unless the scene allows re-insertion; one where the wrist has
//! entered it (the instrument turned over through the incision), with [`StopCause::InsideBody`].
//!
//! A step whose report shows the simulation diverged (NaN, infinite, or a wrist beyond any reach)
//! ends the run with [`StopCause::Diverged`] before the observers see it: what ran before is
//! kept, nothing NaN is recorded.
//!
//! Everything that watches a run is an [`Observer`] of the step reports: the per-step CSV, the
//! rerun recording, the summary statistics, the haptic slide tracker, a progress bar. This is
//! rapier's shape (`PhysicsPipeline::step` takes hooks and event handlers instead of growing a
//! loop per user).

use crate::agent::StopReason;
use crate::world::{StepReport, World};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The number of control steps in `duration` s at `dt` s: the nearest whole number, the one
/// rounding every loop and plan uses.
pub fn steps_in(duration: f64, dt: f64) -> u64 {
    (duration / dt).round() as u64
}

/// What an observer wants after a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// End the run after this step (e.g. a user's callback said so).
    Stop,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopCause {
    /// It ran its duration.
    Completed,
    /// The hand let go (on the last step).
    Hand(StopReason),
    /// The interrupt flag was raised.
    Interrupted,
    /// An observer returned [`Flow::Stop`].
    Observer,
    /// An observer failed (its error is what [`Runner::run`] returns).
    Failed,
    /// The instrument left the body on step `step` (at `t` s): the shaft no longer crosses the
    /// incision (`insertion_depth` m of it beyond the incision: ≤ 0 is the tip above it, ≥ the
    /// instrument's length the wrist below it), and the scene allows no re-insertion
    /// (`incision.reinsertion_radius`). That step is the run's last, recorded.
    InstrumentOut {
        /// The step.
        step: u64,
        /// Its time, s.
        t: f64,
        /// The signed insertion depth then, m.
        insertion_depth: f64,
    },
    /// The wrist point entered the patient's body on step `step` (at `t` s): it is
    /// `wrist_above_skin` m (≤ 0) above the skin plane through the incision
    /// (`incision.skin_normal`), the instrument tilted about 90° or more about the incision,
    /// turned over through it. That step is the run's last, recorded.
    InsideBody {
        /// The step.
        step: u64,
        /// Its time, s.
        t: f64,
        /// The wrist's height above the skin then, m (≤ 0).
        wrist_above_skin: f64,
    },
    /// The simulation diverged on step `step` (at `t` s): `quantity` was not finite or beyond
    /// physical bounds ([`StepReport::divergence`]). That step is not passed to the observers.
    Diverged {
        /// The step.
        step: u64,
        /// Its time, s.
        t: f64,
        /// What diverged.
        quantity: &'static str,
    },
}

impl StopCause {
    /// A step that diverged ([`StepReport::divergence`]): the run ends there, the step not
    /// observed.
    pub fn diverged(report: &StepReport) -> Option<StopCause> {
        report.divergence().map(|quantity| StopCause::Diverged {
            step: report.step,
            t: report.t,
            quantity,
        })
    }

    /// The rules that end a run after an observed step, in this order: the instrument out of
    /// the body (unless the scene allows re-insertion), the wrist inside it, the hand's stop.
    /// [`Runner`] ends by them; a task scores the same predicates
    /// ([`crate::world::through_incision`], [`crate::world::wrist_inside_body`]).
    pub fn after_step(report: &StepReport, world: &World) -> Option<StopCause> {
        if !report.inserted && !world.allows_reinsertion() {
            Some(StopCause::InstrumentOut {
                step: report.step,
                t: report.t,
                insertion_depth: report.insertion_depth,
            })
        } else if crate::world::wrist_inside_body(report.wrist_above_skin) {
            Some(StopCause::InsideBody {
                step: report.step,
                t: report.t,
                wrist_above_skin: report.wrist_above_skin,
            })
        } else {
            report.hand.and_then(|h| h.stop).map(StopCause::Hand)
        }
    }

    /// Why a run ended before its duration, in words (`None` for [`StopCause::Completed`]).
    pub fn early_end(&self) -> Option<String> {
        match self {
            StopCause::Completed => None,
            StopCause::Hand(reason) => Some(format!("the hand stopped: {}", reason.name())),
            StopCause::InstrumentOut {
                t, insertion_depth, ..
            } => Some(format!(
                "instrument out at t = {t} s (insertion depth {insertion_depth} m)"
            )),
            StopCause::InsideBody {
                t,
                wrist_above_skin,
                ..
            } => Some(format!(
                "the wrist entered the body at t = {t} s ({:.1} mm below the skin: the instrument turned over through the incision)",
                -wrist_above_skin * 1e3
            )),
            StopCause::Interrupted => Some("interrupted".into()),
            StopCause::Observer | StopCause::Failed => Some("stopped by an observer".into()),
            StopCause::Diverged { t, quantity, .. } => {
                Some(format!("diverged at t = {t} s: {quantity}"))
            }
        }
    }
}

/// How a run went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOutcome {
    /// Steps run.
    pub steps: u64,
    /// Steps planned (the duration).
    pub planned_steps: u64,
    /// Simulated time, s.
    pub simulated: f64,
    /// Wall-clock time of the loop, s.
    pub wall_clock: f64,
    /// Why it ended.
    pub stop: StopCause,
    /// How a run paced to the wall clock kept its period (`None`: not paced).
    pub realtime: Option<RealtimeStats>,
}

use crate::pacer::{Pacer, Scheduling};
pub use crate::pacer::{RealtimeStats, SPIN_BEFORE_DUE_S};

impl RunOutcome {
    /// Simulated seconds per wall-clock second.
    pub fn real_time_factor(&self) -> f64 {
        self.simulated / self.wall_clock
    }

    /// The hand's stop reason and the time it let go, s, if the hand ended the run.
    pub fn hand_stop(&self) -> Option<(StopReason, f64)> {
        match self.stop {
            StopCause::Hand(r) => Some((r, self.simulated)),
            _ => None,
        }
    }
}

/// Watches a run. `E` is the error type of the caller (each crate's observers convert theirs).
pub trait Observer<E> {
    /// Before the first step, with the number of steps planned.
    fn start(&mut self, _world: &World, _planned_steps: u64) -> Result<(), E> {
        Ok(())
    }

    /// After each step, with its report and the world after it.
    fn step(&mut self, report: &StepReport, world: &World) -> Result<Flow, E>;

    /// Called every few milliseconds while the run waits, before its first step, for its hand
    /// to be taken ([`World::hand_waiting`]); [`Flow::Stop`] ends the run there.
    fn waiting(&mut self, _world: &World) -> Result<Flow, E> {
        Ok(Flow::Continue)
    }

    /// After the last step, however the run ended: flush, close, summarise.
    fn finish(&mut self, _outcome: &RunOutcome, _world: &World) -> Result<(), E> {
        Ok(())
    }
}

/// A closure as an observer: called with (steps done, steps planned); `false` stops the run
/// (a progress bar, a callback).
pub struct OnStep<F> {
    f: F,
    planned: u64,
}

impl<F: FnMut(u64, u64) -> bool> OnStep<F> {
    /// Wraps `f`.
    pub fn new(f: F) -> Self {
        Self { f, planned: 0 }
    }
}

impl<E, F: FnMut(u64, u64) -> bool> Observer<E> for OnStep<F> {
    fn start(&mut self, _world: &World, planned_steps: u64) -> Result<(), E> {
        self.planned = planned_steps;
        Ok(())
    }

    fn step(&mut self, report: &StepReport, _world: &World) -> Result<Flow, E> {
        Ok(if (self.f)(report.step, self.planned) {
            Flow::Continue
        } else {
            Flow::Stop
        })
    }

    fn waiting(&mut self, _world: &World) -> Result<Flow, E> {
        Ok(if (self.f)(0, self.planned) {
            Flow::Continue
        } else {
            Flow::Stop
        })
    }
}

/// Runs a world for a number of steps, through observers.
#[derive(Debug, Clone, Copy)]
pub struct Runner<'a> {
    steps: u64,
    /// Paced to the wall clock, with what the system granted the loop.
    paced: Option<Scheduling>,
    interrupt: Option<&'a AtomicBool>,
}

impl<'a> Runner<'a> {
    /// A run of `duration` s of `world`'s control period (`round(duration / dt)` steps).
    pub fn for_duration(world: &World, duration: f64) -> Self {
        Self::for_steps(steps_in(duration, world.dt()))
    }

    /// A run of `steps` steps.
    pub fn for_steps(steps: u64) -> Self {
        Self {
            steps,
            paced: None,
            interrupt: None,
        }
    }

    /// Paces the loop to the wall clock (one control period per `dt` of real time), for live
    /// hands, on the normal scheduler (see [`Runner::paced`]).
    pub fn realtime(mut self, on: bool) -> Self {
        self.paced = on.then(Scheduling::default);
        self
    }

    /// Paces the loop to the wall clock with the scheduling the system granted its thread
    /// ([`crate::pacer::request_realtime`], asked by the caller before the run): it sleeps to
    /// each absolute deadline less a short spin ([`crate::pacer`]).
    pub fn paced(mut self, scheduling: Scheduling) -> Self {
        self.paced = Some(scheduling);
        self
    }

    /// Ends the run cleanly, after the step in progress, once `flag` is raised (Ctrl-C).
    pub fn interrupt(mut self, flag: &'a AtomicBool) -> Self {
        self.interrupt = Some(flag);
        self
    }

    /// Steps planned.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// A hand that waits for its person holds the run before its first step (no hand-less
    /// steps, and the paced clock starts after): the observers may end the wait, as may the
    /// interrupt. `Some`: why the run ends before its first step.
    fn wait_for_hand<E>(
        &self,
        world: &mut World,
        observers: &mut [&mut dyn Observer<E>],
    ) -> Result<Option<StopCause>, E> {
        while world.hand_waiting() {
            if self.interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                return Ok(Some(StopCause::Interrupted));
            }
            for o in observers.iter_mut() {
                if o.waiting(world)? == Flow::Stop {
                    return Ok(Some(StopCause::Observer));
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(None)
    }

    /// Starts every observer, then waits for the hand: how the run ends before its first step
    /// (`Completed`: it goes on), or the first observer error.
    fn begin<E>(
        &self,
        world: &mut World,
        observers: &mut [&mut dyn Observer<E>],
    ) -> Result<StopCause, E> {
        for o in observers.iter_mut() {
            o.start(world, self.steps)?;
        }
        Ok(self
            .wait_for_hand(world, observers)?
            .unwrap_or(StopCause::Completed))
    }

    /// Every observer's step after `report`: `Stop` if any asked for it (all are called), or
    /// the first error (those after it are not called).
    fn observe_step<E>(
        observers: &mut [&mut dyn Observer<E>],
        report: &StepReport,
        world: &World,
    ) -> Result<Flow, E> {
        let mut flow = Flow::Continue;
        for o in observers.iter_mut() {
            if o.step(report, world)? == Flow::Stop {
                flow = Flow::Stop;
            }
        }
        Ok(flow)
    }

    /// Runs `world`, calling every observer after each step, and finishes every observer at
    /// the end, however the run ended. The first observer error ends the run and is returned
    /// (after the others were finished, so what ran before is kept).
    pub fn run<E>(
        &self,
        world: &mut World,
        observers: &mut [&mut dyn Observer<E>],
    ) -> Result<RunOutcome, E> {
        let dt = world.dt();
        let mut first_error = None;
        let mut stop = match self.begin(world, observers) {
            Ok(cause) => cause,
            Err(e) => {
                first_error = Some(e);
                StopCause::Failed
            }
        };
        let mut done = 0;
        // The paced loop's clock starts at its first step (the observers' start, opening files,
        // and the wait for the hand are not a step that was late).
        let mut pacer = self
            .paced
            .map(|s| Pacer::new(Duration::from_secs_f64(dt), s));
        // The loop's wall clock: a wait for the hand is not the run's time.
        let started = Instant::now();
        while stop == StopCause::Completed && done < self.steps {
            if self.interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                stop = StopCause::Interrupted;
                break;
            }
            // A recording of a run cut short ends where that run did: no step more.
            if world.hand_finished() {
                stop = StopCause::Hand(StopReason::EndOfRecording);
                break;
            }
            if let Some(p) = pacer.as_mut() {
                p.step_starts();
            }
            let report = world.step();
            if let Some(diverged) = StopCause::diverged(&report) {
                stop = diverged;
                break;
            }
            done += 1;
            let flow = match Self::observe_step(observers, &report, world) {
                Ok(flow) => flow,
                Err(e) => {
                    first_error = Some(e);
                    stop = StopCause::Failed;
                    break;
                }
            };
            if let Some(p) = pacer.as_mut() {
                p.wait_for(done);
            }
            if let Some(end) = StopCause::after_step(&report, world) {
                stop = end;
                break;
            }
            if flow == Flow::Stop {
                stop = StopCause::Observer;
                break;
            }
        }
        let outcome = RunOutcome {
            steps: done,
            planned_steps: self.steps,
            simulated: done as f64 * dt,
            wall_clock: started.elapsed().as_secs_f64(),
            stop,
            // A period needs two steps: a paced run that ran fewer has no period to report.
            realtime: pacer.as_ref().and_then(Pacer::stats),
        };
        Self::finish(observers, outcome, world, first_error)
    }

    /// Finishes every observer with `outcome`, all of them whichever errs: the run's result,
    /// the first error (`first_error`, the run's own, before any of theirs).
    fn finish<E>(
        observers: &mut [&mut dyn Observer<E>],
        outcome: RunOutcome,
        world: &World,
        mut first_error: Option<E>,
    ) -> Result<RunOutcome, E> {
        for o in observers.iter_mut() {
            if let Err(e) = o.finish(&outcome, world)
                && first_error.is_none()
            {
                first_error = Some(e);
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(outcome),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_early_end_is_said_in_words_and_a_completed_run_says_nothing() {
        assert_eq!(StopCause::Completed.early_end(), None);
        assert_eq!(
            StopCause::Hand(StopReason::FullyInserted)
                .early_end()
                .as_deref(),
            Some("the hand stopped: fully-inserted")
        );
        let out = StopCause::InstrumentOut {
            step: 116,
            t: 0.116,
            insertion_depth: -1e-4,
        };
        assert_eq!(
            out.early_end().as_deref(),
            Some("instrument out at t = 0.116 s (insertion depth -0.0001 m)")
        );
    }
}
