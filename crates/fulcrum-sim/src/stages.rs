//! Per-stage timers of [`crate::world::World::step`]: where a step's time goes, measured by the
//! step itself (as rapier's pipeline counters time its own stages), so that the breakdown a
//! report shows comes from the tool and not from a one-off profile.
//!
//! Off by default. When on, each stage boundary reads the monotonic clock once (a lap): a step
//! with one physics substep crosses 12 boundaries, each further substep 7 more; `fulcrum bench`
//! reports what they cost together (0.4–0.8 µs a step on the CI machine, noisy). When off, a
//! boundary is one predictable branch. Timing never changes a number the step computes.

use std::time::Instant;

/// One stage of the step, in the order ARCHITECTURE.md lists them. The physics substeps repeat
/// the stages from [`Stage::Incision`] to [`Stage::BodyWall`] once per substep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// The hand acts on what it perceives (`agent/`).
    Hand,
    /// The impedance controller, the virtual wall at the selected tip estimate and the torques
    /// (`controller.rs`, `haptics.rs`).
    Controller,
    /// The incision's position and velocity, and where the shaft crosses it (`motion.rs`).
    Incision,
    /// The body-wall model: its wrench, implicit part, state update, and whether the trocar
    /// holds the shaft (`body_wall/`).
    BodyWall,
    /// The trocar moved with the incision, and its joint given the wall's spring when that
    /// changed (`physics.rs`).
    Trocar,
    /// rapier: forces and torques applied, one pipeline step (`physics.rs`).
    Physics,
    /// The arm's forward kinematics of the true joints after a substep (`arm.rs`).
    Kinematics,
    /// The joint sensors, and the kinematics of the measured joints (`sensors.rs`).
    Sensors,
    /// The fulcrum estimators and tip estimates (`fulcrum-estimation`).
    Estimators,
    /// The truth after the step and the step's report (`world/step.rs`).
    Report,
}

impl Stage {
    /// Every stage, in step order.
    pub const ALL: [Stage; 10] = [
        Stage::Hand,
        Stage::Controller,
        Stage::Incision,
        Stage::BodyWall,
        Stage::Trocar,
        Stage::Physics,
        Stage::Kinematics,
        Stage::Sensors,
        Stage::Estimators,
        Stage::Report,
    ];

    /// The stage's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Hand => "hand",
            Stage::Controller => "controller + virtual wall",
            Stage::Incision => "incision",
            Stage::BodyWall => "body wall",
            Stage::Trocar => "trocar joint update",
            Stage::Physics => "physics (rapier)",
            Stage::Kinematics => "kinematics",
            Stage::Sensors => "sensors",
            Stage::Estimators => "estimators",
            Stage::Report => "report",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Time spent in each stage over some steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    seconds: [f64; Stage::ALL.len()],
    steps: u64,
}

impl StageTimes {
    /// Steps timed.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Seconds spent in `stage` over every step timed.
    pub fn total(&self, stage: Stage) -> f64 {
        self.seconds[stage.index()]
    }

    /// Mean seconds per step in `stage` (0 before a step is timed).
    pub fn per_step(&self, stage: Stage) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.total(stage) / self.steps as f64
        }
    }

    /// Mean seconds per step in every stage together.
    pub fn sum_per_step(&self) -> f64 {
        Stage::ALL.iter().map(|&s| self.per_step(s)).sum()
    }
}

/// The clock a world laps at each stage boundary.
#[derive(Debug, Clone)]
pub(crate) struct StageClock {
    on: bool,
    last: Instant,
    times: StageTimes,
}

impl Default for StageClock {
    fn default() -> Self {
        Self {
            on: false,
            last: Instant::now(),
            times: StageTimes::default(),
        }
    }
}

impl StageClock {
    /// Starts or stops timing (what was timed is kept).
    pub(crate) fn set(&mut self, on: bool) {
        self.on = on;
    }

    /// Forgets what was timed.
    pub(crate) fn reset(&mut self) {
        self.times = StageTimes::default();
    }

    pub(crate) fn times(&self) -> &StageTimes {
        &self.times
    }

    /// A step begins: the clock starts from here.
    #[inline]
    pub(crate) fn start(&mut self) {
        if self.on {
            self.last = Instant::now();
        }
    }

    /// The time since the last boundary was spent in `stage`.
    #[inline]
    pub(crate) fn lap(&mut self, stage: Stage) {
        if self.on {
            let now = Instant::now();
            self.times.seconds[stage.index()] += now.duration_since(self.last).as_secs_f64();
            self.last = now;
        }
    }

    /// A step ended (after its last lap).
    #[inline]
    pub(crate) fn step_done(&mut self) {
        if self.on {
            self.times.steps += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_idle_clock_times_nothing_and_a_running_one_puts_each_lap_in_its_stage() {
        let mut c = StageClock::default();
        c.start();
        c.lap(Stage::Hand);
        c.step_done();
        assert_eq!(*c.times(), StageTimes::default());

        c.set(true);
        c.start();
        std::thread::sleep(std::time::Duration::from_millis(2));
        c.lap(Stage::Physics);
        c.lap(Stage::Report);
        c.step_done();
        let t = c.times();
        assert_eq!(t.steps(), 1);
        // The sleep is in the physics lap, not the next one (a lap starts where the last ended).
        assert!(t.total(Stage::Physics) >= 2e-3, "{t:?}");
        assert!(t.total(Stage::Report) < t.total(Stage::Physics), "{t:?}");
        assert_eq!(t.total(Stage::Hand), 0.0);
        let sum: f64 = Stage::ALL.iter().map(|&s| t.total(s)).sum();
        assert_eq!(t.sum_per_step(), sum);

        c.reset();
        assert_eq!(c.times().steps(), 0);
        assert_eq!(c.times().per_step(Stage::Physics), 0.0);
    }

    #[test]
    fn every_stage_is_listed_once_in_step_order() {
        for (i, s) in Stage::ALL.iter().enumerate() {
            assert_eq!(s.index(), i, "{s:?}");
        }
        let names: std::collections::HashSet<_> = Stage::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names.len(), Stage::ALL.len());
    }
}
