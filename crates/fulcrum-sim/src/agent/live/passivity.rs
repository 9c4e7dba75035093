//! The time-domain passivity observer and controller of Hannaford & Ryu (2002) on the virtual
//! coupling of a `position` stream.
//!
//! The one-port is everything behind the device's handle: the coupling, the robot and what it
//! touches. The device pushes on it with the coupling's force `F` (the force the coupling pulls
//! the robot's handle with; the device displays `−F`) while its handle moves at `v`; the energy
//! that has flowed from the device into the simulation is observed step by step,
//!
//! ```text
//! E(n) = Σ_{k ≤ n} F(k) · v(k) · T
//! ```
//!
//! A passive one-port never gives back more than it took: `E(n) ≥ 0` on every step. A step with
//! `E(n) < 0` is one on which the coupling has been active — the simulation (a delay, a stiff
//! wall sampled too slowly, a device velocity out of date) returned energy it never received,
//! which a person feels as a buzz or a kick. The controller, when switched on
//! (`agent.passivity_controller`), adds on such a step the damping that dissipates the excess at
//! the device's port: `α = −E(n) / (T |v(n)|²)`, the device displays `−F − α v` instead of `−F`,
//! and the observed energy is `E(n) + α |v(n)|² T = 0` again. The robot's side is left as it is.

use nalgebra::Vector3;

/// The largest damping the controller adds, N·s/m: a step whose velocity is nearly zero would
/// otherwise ask for an unbounded one (and a display clamped to the hand's `max_force` anyway).
pub const MAX_PASSIVITY_DAMPING: f64 = 1000.0;

/// The observer's running account, and the controller when it is on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Passivity {
    /// The control period, s.
    period: f64,
    /// Whether the controller acts.
    controller: bool,
    /// Observed energy into the simulation, J (after the controller's correction).
    energy_j: f64,
    /// The least and the largest it has been, J.
    min_energy_j: f64,
    max_energy_j: f64,
    /// Steps on which the observed energy was negative (before the controller's correction).
    active_steps: u64,
    /// Energy the controller dissipated, J.
    dissipated_j: f64,
    /// The last step's power into the simulation, W.
    power_w: f64,
}

/// What the observer has seen, as a run's summary gives it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PassivityStats {
    /// Observed energy into the simulation at the end, J.
    pub energy_j: f64,
    /// Its least value over the run, J (negative: the coupling was active).
    pub min_energy_j: f64,
    /// Its largest value over the run, J.
    pub max_energy_j: f64,
    /// Steps on which it was negative (the coupling active), before any correction.
    pub active_steps: u64,
    /// Energy the passivity controller dissipated, J (0 without it).
    pub dissipated_j: f64,
}

/// One step of the observer, as the coupling's CSV gives it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CouplingStep {
    /// Power from the device into the simulation on the step, W.
    pub power_w: f64,
    /// Observed energy so far, J (after the controller's correction).
    pub energy_j: f64,
    /// Energy the controller dissipated so far, J.
    pub dissipated_j: f64,
}

impl Passivity {
    /// The observer at control period `period` s; `controller`: with the controller.
    pub fn new(period: f64, controller: bool) -> Self {
        Self {
            period,
            controller,
            energy_j: 0.0,
            min_energy_j: 0.0,
            max_energy_j: 0.0,
            active_steps: 0,
            dissipated_j: 0.0,
            power_w: 0.0,
        }
    }

    /// A step of the coupling: it pulls the robot with `force` N while the device's handle moves
    /// at `velocity` m/s. Returns the damping force the controller asks the device to display
    /// besides, N (`None` without the controller, or while the coupling is passive); what the
    /// device is then given is booked with [`Passivity::displayed`].
    pub fn step(&mut self, force: &Vector3<f64>, velocity: &Vector3<f64>) -> Option<Vector3<f64>> {
        self.power_w = force.dot(velocity);
        self.energy_j += self.power_w * self.period;
        let mut extra = None;
        if self.energy_j < 0.0 {
            self.active_steps += 1;
            let v2 = velocity.norm_squared();
            if self.controller && v2 > 0.0 {
                let alpha = (-self.energy_j / (self.period * v2)).min(MAX_PASSIVITY_DAMPING);
                extra = Some(-alpha * velocity);
            }
        }
        self.min_energy_j = self.min_energy_j.min(self.energy_j);
        self.max_energy_j = self.max_energy_j.max(self.energy_j);
        extra
    }

    /// The damping the device was actually given on this step (the controller's request after
    /// the display's force limit), with the handle at `velocity`: the energy it dissipates is
    /// booked, once.
    pub fn displayed(&mut self, damping: &Vector3<f64>, velocity: &Vector3<f64>) {
        let dissipated = -damping.dot(velocity) * self.period;
        self.energy_j += dissipated;
        self.dissipated_j += dissipated;
        self.max_energy_j = self.max_energy_j.max(self.energy_j);
    }

    /// A step without the coupling (no `position` command acting): no power flows through it.
    pub fn idle(&mut self) {
        self.power_w = 0.0;
    }

    /// The account so far.
    pub fn stats(&self) -> PassivityStats {
        PassivityStats {
            energy_j: self.energy_j,
            min_energy_j: self.min_energy_j,
            max_energy_j: self.max_energy_j,
            active_steps: self.active_steps,
            dissipated_j: self.dissipated_j,
        }
    }

    /// The last step, for the coupling's CSV.
    pub fn last(&self) -> CouplingStep {
        CouplingStep {
            power_w: self.power_w,
            energy_j: self.energy_j,
            dissipated_j: self.dissipated_j,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-3;

    /// A damper (F = b v against the device) only takes energy: E = Σ b v² T ≥ 0, never active.
    #[test]
    fn a_damper_is_passive() {
        let mut p = Passivity::new(T, false);
        let b = 10.0;
        for k in 0..1000 {
            let v = Vector3::new((k as f64 * 0.01).sin(), 0.0, 0.0);
            p.step(&(b * v), &v);
        }
        let s = p.stats();
        assert_eq!(s.active_steps, 0);
        assert!(s.min_energy_j >= 0.0 && s.energy_j > 0.0);
        // Σ b sin²(0.01 k) T over 1000 steps, in closed form: b T (n/2 − sin(n·0.01)cos((n−1)·0.01)/(2 sin 0.01)).
        let n = 1000.0_f64;
        let a = 0.01_f64;
        let expected = b * T * (n / 2.0 - (n * a).sin() * ((n - 1.0) * a).cos() / (2.0 * a.sin()));
        assert!(
            (s.energy_j - expected).abs() < 1e-9,
            "{} vs {expected}",
            s.energy_j
        );
    }

    /// A negative damper (F = −b v: a delayed coupling in the limit) gives energy out: observed
    /// negative from the first moving step; the controller brings it back to zero on every step
    /// and dissipates exactly what the one-port generated.
    #[test]
    fn the_controller_dissipates_what_an_active_coupling_generates() {
        let (mut open, mut closed) = (Passivity::new(T, false), Passivity::new(T, true));
        let b = 2.0;
        let mut generated = 0.0;
        for k in 1..=500 {
            let v = Vector3::new(0.0, 0.05 * (k as f64 * 0.02).cos(), 0.02);
            let f = -b * v;
            generated += b * v.norm_squared() * T;
            open.step(&f, &v);
            let extra = closed.step(&f, &v).expect("active: damped");
            // The added force opposes the handle's motion (a damper).
            assert!(extra.dot(&v) <= 0.0);
            closed.displayed(&extra, &v);
            assert!(closed.stats().energy_j.abs() < 1e-15, "step {k}");
        }
        assert_eq!(open.stats().active_steps, 500);
        assert!((open.stats().energy_j + generated).abs() < 1e-12);
        assert!((closed.stats().dissipated_j - generated).abs() < 1e-12);
        assert_eq!(closed.stats().active_steps, 500);
    }

    /// A handle at rest: no power, whatever the force; the controller asks nothing of a zero
    /// velocity (no division by it).
    #[test]
    fn a_still_handle_exchanges_no_energy() {
        let mut p = Passivity::new(T, true);
        let extra = p.step(&Vector3::new(5.0, -3.0, 1.0), &Vector3::zeros());
        assert_eq!(extra, None);
        assert_eq!(p.stats(), PassivityStats::default());
    }
}
