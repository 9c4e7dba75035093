//! The agent's hand (HapticWall): where the tip is aimed, the force the hand puts on the
//! handle each physics step, and the response time's lag of what it is commanded.

use super::{ActionMode, TaskEnv};
use nalgebra::{Point3, Vector3};

impl TaskEnv {
    /// Where the tip is with the handle at `handle` and the shaft through the incision.
    pub(super) fn aimed_tip(&self, handle: &Point3<f64>) -> Point3<f64> {
        let incision = self.world.truth().incision_world;
        let u = incision - handle;
        handle + u * (self.world.arm().instrument_length / u.norm().max(1e-9))
    }

    /// Where the handle must be for the shaft, through the incision, to put its tip at `tip`.
    pub(super) fn handle_for(&self, tip: &Point3<f64>) -> Point3<f64> {
        let incision = self.world.truth().incision_world;
        let u = incision - tip;
        tip + u * (self.world.arm().instrument_length / u.norm().max(1e-9))
    }

    /// The hand's force this physics step (HapticWall).
    pub(super) fn hand_force(&mut self) -> Vector3<f64> {
        let dt = self.world.dt();
        let wrist = self.world.truth().wrist_world;
        let v = self.world.handle_velocity_world();
        // The set point stays within the reach of the hand's strength (a leash).
        let reach = self.cfg.max_force / self.hand.stiffness;
        let leash = |p: Point3<f64>| {
            let off = p - wrist;
            if off.norm() > reach {
                wrist + off * (reach / off.norm())
            } else {
                p
            }
        };
        let (target, target_velocity) = match self.cfg.action {
            ActionMode::Force => return self.episode.response,
            ActionMode::Hand => {
                let ep = &mut self.episode;
                ep.set_point = leash(ep.set_point + ep.response * dt);
                (ep.set_point, ep.response)
            }
            ActionMode::Tip => {
                // The aim moves; the handle's target follows it through the incision. An aim
                // the hand cannot reach is pulled back to what the leashed handle reaches.
                let aim = self.episode.tip_aim + self.episode.response * dt;
                let wanted = self.handle_for(&aim);
                let target = leash(wanted);
                self.episode.tip_aim = if target == wanted {
                    aim
                } else {
                    self.aimed_tip(&target)
                };
                let previous = std::mem::replace(&mut self.episode.set_point, target);
                (target, (target - previous) / dt)
            }
        };
        let f = self.hand.force(&target, &target_velocity, &wrist, &v);
        let n = f.norm();
        if n > self.cfg.max_force {
            f * (self.cfg.max_force / n)
        } else {
            f
        }
    }

    /// What the hand (or the wrist target) does this physics step: the command through the
    /// response time's first-order lag (backward Euler: stable for any step), or the command.
    pub(super) fn respond(&mut self) {
        let ep = &mut self.episode;
        ep.response = if self.cfg.response_time > 0.0 {
            let dt = self.world.dt();
            ep.response + (ep.command - ep.response) * (dt / (self.cfg.response_time + dt))
        } else {
            ep.command
        };
    }
}
