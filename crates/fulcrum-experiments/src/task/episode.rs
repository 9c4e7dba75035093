//! An episode's start: its scene drawn and built (randomized tasks: the setting of its seed),
//! its recording opened, the scripted subject's warm start run, its score begun.

use super::{
    CircleScore, MAX_REDRAWS, Score, Setting, TaskConfig, TaskEnv, TaskError, TaskKind, Tissue,
    randomize,
};
use fulcrum_record::{RecordOptions, RrdRecorder, RrdTarget};
use fulcrum_sim::agent::HandPhase;
use fulcrum_sim::scene::{AgentSection, CompiledScene, Scene};
use fulcrum_sim::world::{StepInput, World};
use nalgebra::Vector3;

impl TaskEnv {
    /// Builds the episode of `seed` and starts it. A randomized HapticWall whose scripted
    /// warm start leaves the tip out of soft contact (about 5 % of the default ranges' draws:
    /// the approach along a wall tilted towards the robot's base stops short of the tilt) is
    /// drawn again from a seed derived from `seed` and the attempt, up to [`MAX_REDRAWS`]
    /// times: the episodes that start well are the ones their seed draws, and the others are
    /// the same for the same seed.
    pub(super) fn begin(&mut self, seed: u64, record: bool) -> Result<(), TaskError> {
        let mut draw = seed;
        for attempt in 1..=MAX_REDRAWS {
            self.build(draw)?;
            if self.base.is_none() || self.cfg.kind != TaskKind::HapticWall {
                break;
            }
            self.start_episode(false)?;
            if attempt == MAX_REDRAWS || !self.starts_out_of_contact() {
                break;
            }
            draw = crate::stats::run_seed(seed, attempt as usize, 1);
        }
        if self.base.is_some() && self.cfg.kind == TaskKind::HapticWall {
            // The warm start ran; recorded, it runs again (the same steps) into the recording.
            if !(record && self.cfg.record.is_some()) {
                self.episodes += u64::from(record);
                return Ok(());
            }
            self.build(draw)?;
        }
        self.start_episode(record)
    }

    /// Builds the scene and the world of `seed` (randomized: its drawn setting).
    pub(super) fn build(&mut self, seed: u64) -> Result<(), TaskError> {
        if self.base.is_some() {
            let (scene, setting) =
                Self::episode_scene(&self.scene, self.base.as_ref(), &self.cfg, seed)?;
            self.scene = scene;
            self.setting = setting;
            self.world = World::new(&self.scene).map_err(|e| match &self.setting {
                Some(drawn) => drawn_error(seed, drawn, &e),
                None => e.into(),
            })?;
        } else {
            self.scene.set_seed(seed);
            self.world = World::new(&self.scene)?;
        }
        Ok(())
    }

    /// A randomized HapticWall's warm start that left the true tip out of the contact band.
    fn starts_out_of_contact(&self) -> bool {
        let band = self.cfg.haptic.contact_band;
        let penetration = self
            .episode
            .last
            .and_then(|r| r.wall)
            .map(|w| w.true_penetration);
        penetration.is_some_and(|p| !(band[0]..=band[1]).contains(&p))
    }

    /// The scene of an episode with `seed`: `scene` itself, or (randomized) `base` with the
    /// setting drawn from `seed`, compiled (every value checked again).
    pub(super) fn episode_scene(
        scene: &CompiledScene,
        base: Option<&Scene>,
        cfg: &TaskConfig,
        seed: u64,
    ) -> Result<(CompiledScene, Option<Setting>), TaskError> {
        let (Some(base), Some(ranges)) = (base, cfg.randomize.as_ref()) else {
            return Ok((scene.clone().with_seed(seed), None));
        };
        let (drawn, setting) = randomize::apply(base, cfg.kind, ranges, seed);
        let compiled = drawn
            .compile(scene.path())
            .map_err(|e| TaskError::Argument {
                field: "randomize",
                value: format!("the setting drawn for seed {seed}"),
                requirement: format!("a valid scene; {e}"),
            })?;
        Ok((compiled.with_seed(seed), Some(setting)))
    }

    /// What this episode drew (randomized tasks; `None`: the scene as written).
    pub fn setting(&self) -> Option<&Setting> {
        self.setting.as_ref()
    }

    /// Starts an episode on the world just built; `record`: with its recording (the episodes
    /// of `reset`, not the one a constructor prepares).
    pub(super) fn start_episode(&mut self, record: bool) -> Result<(), TaskError> {
        self.episode = Self::placeholder(&self.world, &self.cfg, self.criterion)?;
        if let Some(dir) = self.cfg.record.clone().filter(|_| record) {
            let file = self.new_recording_file(&dir)?;
            let name = self.scene.name_or(&self.path);
            let text = toml::to_string(self.scene.scene()).unwrap_or_default();
            self.episode.recorder = Some(RrdRecorder::new(
                &RrdTarget::File(file),
                &name,
                &text,
                &self.world,
                RecordOptions::default(),
            )?);
        }
        self.episodes += u64::from(record);
        let warm = self.cfg.kind == TaskKind::HapticWall
            && (self.cfg.warm_start || self.cfg.scripted)
            && matches!(self.scene.agent, Some(AgentSection::Scripted(_)));
        if warm {
            self.warm_start()?;
        }
        let ep = &mut self.episode;
        ep.start_wrist = self.world.truth().wrist_world;
        if let Score::Circle(_) = ep.score {
            let e = self.estimate_error();
            let mut score = CircleScore::new(self.cfg.circle, e);
            if let Some(clearance) = self
                .setting
                .map(|s| s.tissue_clearance)
                .filter(|c| c.is_finite())
            {
                // The tissue lies `clearance` below where the tip starts.
                let truth = self.world.truth();
                let up =
                    nalgebra::Unit::new_normalize(Vector3::from(self.scene.incision.skin_normal));
                let depth = (truth.incision_world - truth.tip_world).dot(&up) + clearance;
                score = score.with_tissue(Tissue { up, depth });
            }
            if self.cfg.randomize.is_some() {
                score = score.forfeiting();
            }
            self.episode.score = Score::Circle(score);
        }
        Ok(())
    }

    /// Runs the scene's scripted subject up to the start of its slide.
    fn warm_start(&mut self) -> Result<(), TaskError> {
        let limit = fulcrum_sim::run::steps_in(self.scene.duration.get(), self.world.dt());
        for _ in 0..limit {
            let report = self.world.step_with(&StepInput::default());
            self.record(&report)?;
            let fail = |reason: String| TaskError::WarmStart {
                scene: self.path.clone(),
                reason,
            };
            if let Some(q) = report.divergence() {
                return Err(fail(format!("the simulation diverged ({q})")));
            }
            let hand = report.hand.as_ref();
            if let Some(stop) = hand.and_then(|h| h.stop) {
                return Err(fail(format!("the subject stopped ({})", stop.name())));
            }
            self.episode.last = Some(report);
            if let Some(h) = hand
                && h.phase == HandPhase::Slide
            {
                self.episode.set_point = h.target_world.unwrap_or(report.truth.wrist_world);
                self.episode.tip_aim = self.aimed_tip(&self.episode.set_point);
                return Ok(());
            }
        }
        Err(TaskError::WarmStart {
            scene: self.path.clone(),
            reason: format!(
                "no slide within the scene's duration ({} s)",
                self.scene.duration
            ),
        })
    }
}

/// A drawn setting the world cannot be built in (ranges that fit each field alone, but not
/// together: an unreachable start), naming the seed and the values drawn.
pub(super) fn drawn_error(seed: u64, drawn: &Setting, e: &dyn std::fmt::Display) -> TaskError {
    let values = Setting::NAMES
        .iter()
        .zip(drawn.values())
        .filter(|(_, v)| !v.is_nan())
        .map(|(n, v)| format!("{n} = {}", fulcrum_sim::scene::number_text(v)))
        .collect::<Vec<_>>()
        .join(", ");
    TaskError::Argument {
        field: "randomize",
        value: format!("the setting drawn for seed {seed} ({values})"),
        requirement: format!("a scene the world can be built in; {e}"),
    }
}
