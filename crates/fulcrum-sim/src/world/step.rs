//! The world's one step, stage by stage (ARCHITECTURE.md's table): hand, controller and
//! virtual wall, body wall, physics, sensors, estimators.

use super::*;

impl World {
    /// One control period: the stages of ARCHITECTURE.md in order.
    pub fn step(&mut self) -> StepReport {
        self.step_with(&StepInput::default())
    }

    /// One control period with inputs from outside the scene (a policy's action): the hand's
    /// force or the wrist target, for this step only.
    pub fn step_with(&mut self, input: &StepInput) -> StepReport {
        self.clock.start();
        let t0 = self.step as f64 * self.dt;
        let t1 = (self.step + 1) as f64 * self.dt;
        // 1–2. The hand, on what it perceives of the state at t0 (the incision moves with t).
        let hand = match input.hand_force_world {
            Some(force_world) => Some(HandReport::external(force_world)),
            None => self.hand_acts(t0),
        };
        self.clock.lap(Stage::Hand);
        // 3. The controller on the measured joints; the virtual wall at the selected tip.
        let (command, target, mut wall) = self.control(t0, input.wrist_target_world);
        self.clock.lap(Stage::Controller);
        // 4–5. The body wall and the physics.
        let (wrist_before, dir_before) = (self.pose_true.wrist_world(), self.pose_true.dir_world());
        let hand_force = hand.map_or_else(Vector3::zeros, |h| h.force_world);
        self.integrate(t0, &command, &hand_force);
        self.step += 1;
        // 6. What the robot measures.
        let sample = self.sense(t1);
        self.clock.lap(Stage::Sensors);
        // 7. The estimators.
        let _ = self.bank.update(&sample);
        self.clock.lap(Stage::Estimators);
        // 8. The report.
        self.truth = Truth {
            wrist_world: self.pose_true.wrist_world(),
            dir_world: self.pose_true.dir_world(),
            tip_world: self.pose_true.wrist_world()
                + self.pose_true.dir_world().into_inner() * self.arm.instrument_length,
            incision_world: self.incision.position_world(t1),
        };
        self.finish_contacts(wall.as_mut());
        if let Some(h) = &hand {
            self.send_feedback(t1, h, wall.as_ref());
        }
        let report = StepReport {
            step: self.step,
            t: t1,
            truth: self.truth,
            sample,
            body_wall_force_world: self.last_force,
            body_wall_deflection: self.last_deflection,
            insertion_depth: self.truth.insertion_depth(),
            inserted: self.inserted,
            // From the physics' own pose before the step (the truth built for the start is the
            // pose asked for, which an unreachable start does not reach).
            speed: ((self.truth.wrist_world - wrist_before).norm()).max(
                (self.truth.tip_world
                    - (wrist_before + dir_before.into_inner() * self.arm.instrument_length))
                    .norm(),
            ) / self.dt,
            wrist_above_skin: height_above_skin(
                &self.truth.wrist_world,
                &self.truth.incision_world,
                &self.skin_normal_world,
            ),
            torques: command.torques,
            torque_limited: command.torque_limited,
            target_world: target,
            hand,
            wall,
        };
        self.clock.lap(Stage::Report);
        self.clock.step_done();
        report
    }

    /// Starts (`true`) or stops the per-stage timers of [`World::step`]; what they timed is
    /// kept until [`World::reset_stage_times`]. Timing changes no number the step computes.
    pub fn time_stages(&mut self, on: bool) {
        self.clock.set(on);
    }

    /// What the per-stage timers measured since they were last reset.
    pub fn stage_times(&self) -> &StageTimes {
        self.clock.times()
    }

    /// Forgets what the per-stage timers measured.
    pub fn reset_stage_times(&mut self) {
        self.clock.reset();
    }

    /// The wall's and the fixtures' contacts, judged at the true tip after the physics.
    fn finish_contacts(&mut self, wall: Option<&mut WallReport>) {
        if let (Some(w), Some(renderer)) = (wall, self.wall.as_ref()) {
            renderer.finish(w, &self.truth.tip_world);
        }
        let shaft = self.truth.shaft_below_incision(self.arm.instrument_length);
        for f in &mut self.fixtures {
            f.finish(&self.truth.tip_world, &shaft);
        }
    }

    /// The step's state, sent to a hand's device that wants it (a live hand's reply).
    fn send_feedback(&mut self, t1: f64, hand: &HandReport, wall: Option<&WallReport>) {
        let wants = self
            .hand
            .as_ref()
            .and_then(|a| a.device())
            .is_some_and(|d| d.wants_feedback());
        if wants {
            let state = self.feedback(t1, hand, wall);
            if let Some(device) = self.hand.as_mut().and_then(|a| a.device_mut()) {
                device.feedback(&state);
            }
        }
    }

    /// What a hand with a device is told after the step that ended at `t1`.
    fn feedback(&self, t1: f64, hand: &HandReport, wall: Option<&WallReport>) -> HandFeedback {
        let at = self
            .wall
            .as_ref()
            .map(WallRenderer::render_at)
            .or_else(|| self.fixtures.first().map(FixtureRenderer::render_at));
        HandFeedback {
            t: t1,
            handle_world: self.truth.wrist_world,
            handle_velocity_world: self.handle_velocity_world(),
            haptic_force_world: self.last_haptic_force_world(),
            tip_estimate_world: at.and_then(|a| a.tip(&self.bank)),
            tip_true_world: self.truth.tip_world,
            fulcrum_estimate_world: at.and_then(|a| a.fulcrum(&self.bank)),
            wall_penetration_true: wall.map(|w| w.true_penetration).filter(|p| p.is_finite()),
            phase: hand.phase,
            stop: hand.stop,
        }
    }

    /// Stage 2: the hand acts on what it perceives at `t0`.
    fn hand_acts(&mut self, t0: f64) -> Option<HandReport> {
        self.hand.as_ref()?;
        let v = self.handle_velocity_world();
        let haptic_force_world = self.last_haptic_force_world();
        let agent = self.hand.as_mut()?;
        let action: HandAction = agent.act(&Perception {
            t: t0,
            handle_world: self.truth.wrist_world,
            handle_velocity_world: v,
            incision_world: self.incision.position_world(t0),
            haptic_force_world,
            tip_world: self.truth.tip_world,
        });
        Some(HandReport {
            force_world: action.force_world,
            phase: action.phase,
            stop: action.stop,
            target_world: agent.target_world(),
        })
    }

    /// Stage 3: impedance towards the target (or damping alone when a hand moves the robot),
    /// the virtual wall at the selected tip estimate, gravity; all on the measured joints.
    fn control(
        &mut self,
        t0: f64,
        target_override: Option<Point3<f64>>,
    ) -> (Command, Option<Point3<f64>>, Option<WallReport>) {
        let wrist_meas = self.pose_meas.wrist_world();
        let (mut force, target) =
            self.controller
                .impedance_force(t0, self.dt, &wrist_meas, target_override);
        let wall = self.wall.as_mut().map(|renderer| {
            renderer.render(&self.bank, &wrist_meas, self.arm.instrument_length, self.dt)
        });
        if let Some(w) = &wall {
            force += w.haptic_force_world;
        }
        for f in &mut self.fixtures {
            force += f.render(&self.bank, &wrist_meas, self.arm.instrument_length, self.dt);
        }
        let command = self.controller.torques(&self.arm, &self.pose_meas, &force);
        (command, target, wall)
    }

    /// Stages 4–5: physics substeps, the body wall recomputed on each; the motors act about the
    /// true joint axes. Leaves `q_true` and `pose_true` at the state after the step.
    fn integrate(&mut self, t0: f64, command: &Command, hand_force: &Vector3<f64>) {
        let last = self.arm.chain.links.len() - 1;
        let axes: [Vector3<f64>; 3] = std::array::from_fn(|c| {
            self.arm
                .joint_axis_world(self.arm.actuated[c], &self.pose_true)
        });
        let sub_dt = self.dt / self.substeps as f64;
        for s in 0..self.substeps {
            let t = t0 + s as f64 * sub_dt;
            let shaft = self.shaft_state(t);
            self.clock.lap(Stage::Incision);
            // Out of the body the wall holds nothing: no force, and the joint's spring is zero.
            // (Whether it is in was decided at the end of the last substep, `engage` below, or
            // at the start pose.)
            let (wrench, implicit) = if self.inserted {
                (
                    self.body_wall.wrench(&shaft, sub_dt),
                    // The linear lateral part is integrated implicitly by the trocar joint; only
                    // the rest of the model's force is applied explicitly. The joint takes the
                    // part the model declares now (a nonlinear model declares its tangent at the
                    // last deflection).
                    self.body_wall.implicit_lateral(sub_dt),
                )
            } else {
                (BodyWallWrench::default(), ImplicitLateral::default())
            };
            let explicit = wrench.force_world - implicit.force(&shaft);
            self.clock.lap(Stage::BodyWall);
            self.physics.update_trocar(
                &self.incision.position_world(t + sub_dt),
                &shaft.dir_world,
                &implicit,
            );
            self.clock.lap(Stage::Trocar);
            self.physics.clear_forces();
            for (c, axis) in axes.iter().enumerate() {
                self.physics
                    .apply_joint_torque(self.arm.actuated[c], axis, command.torques[c]);
            }
            self.physics
                .apply_force_at_point(last, &explicit, &shaft.crossing_world());
            self.physics.apply_torque(last, &wrench.torque_world);
            // The hand holds the handle at the wrist point: no torque on the passive wrist.
            self.physics
                .apply_force_at_point(last, hand_force, &shaft.wrist_world);
            // Fixtures with a collider touch the true instrument.
            if self.fixtures.iter().any(FixtureRenderer::has_collider) {
                let tip =
                    shaft.wrist_world + shaft.dir_world.into_inner() * self.arm.instrument_length;
                for f in &mut self.fixtures {
                    if let Some((force, at)) = f.touch(&shaft.wrist_world, &tip, sub_dt) {
                        self.physics.apply_force_at_point(last, &force, &at);
                    }
                }
            }
            self.last_force = wrench.force_world;
            self.last_deflection = if self.inserted {
                shaft.lateral_offset().norm()
            } else {
                0.0
            };
            self.physics.step();
            self.clock.lap(Stage::Physics);
            // The true kinematics after the substep: computed once, used by the model's
            // state update, the next substep, the sensors and the report.
            self.physics.read_joint_positions(&mut self.q_true);
            self.arm.pose(&self.q_true, &mut self.pose_true);
            self.clock.lap(Stage::Kinematics);
            let after = self.shaft_state(t + sub_dt);
            self.clock.lap(Stage::Incision);
            if self.inserted {
                self.body_wall.advance(&after, sub_dt);
            }
            // Whether the trocar holds the shaft from here: the next substep and the report.
            self.engage(&after);
            self.clock.lap(Stage::BodyWall);
        }
    }

    /// Stage 6: the joint sensors read the true joints; `p~`, `i~` through the URDF kinematics
    /// of the measured joints (kept for the next step's controller).
    fn sense(&mut self, t1: f64) -> Sample {
        let ok = self.sensors.read(
            &self.q_true,
            &self.arm.actuated,
            &self.arm.wrist,
            &mut self.rng,
            &mut self.q_meas,
        );
        self.arm.pose(&self.q_meas, &mut self.pose_meas);
        if ok {
            Sample {
                t: t1,
                p_world: self.pose_meas.wrist_world().coords,
                dir_world: self.pose_meas.dir_world().into_inner(),
            }
        } else {
            Sample::missing(t1)
        }
    }
}
