//! The recorder of a physics scene run ([`RrdRecorder`]): static parts, 1 kHz series, 3D at
//! `rate_3d_hz`; an observer of the one driver.

use crate::blueprint::send_blueprint;
use crate::geometry::{log_fixtures, log_robot_shapes, log_virtual_wall};
use crate::series::{EstimateMarks, SeriesBatch, log_truth_point};
use crate::{RecordError, RecordOptions, RrdTarget, Sink, entity_name, open, p32, rerun_err};
use fulcrum_estimation::alt_azimuth;
use fulcrum_sim::run::{Flow, Observer, RunOutcome};
use fulcrum_sim::world::{StepReport, Truth, World};
use nalgebra::Point3;
use rerun::RecordingStream;
use std::collections::VecDeque;

/// Records a [`World`] run into rerun.
pub struct RrdRecorder {
    sink: Sink,
    options: RecordOptions,
    every_3d: u64,
    batch: SeriesBatch,
    fulcrum_labels: Vec<String>,
    tip_labels: Vec<String>,
    fulcrum_marks: EstimateMarks,
    tip_marks: EstimateMarks,
    link_paths: Vec<String>,
    trail: VecDeque<Point3<f64>>,
    trail_len: usize,
    has_wall: bool,
    has_hand: bool,
}

impl RrdRecorder {
    /// Opens a recording of `world` named after the scene, logs the static parts (scene text,
    /// coordinate frame, robot shapes, series styles).
    pub fn new(
        target: &RrdTarget,
        scene_name: &str,
        scene_text: &str,
        world: &World,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        options.validate()?;
        let (rec, target_name) = open(target, scene_name)?;
        Self::with_stream(rec, target_name.clone(), scene_text, world, options)
            .map_err(|e| rerun_err(&target_name)(e.to_string()))
    }

    fn with_stream(
        rec: RecordingStream,
        target: String,
        scene_text: &str,
        world: &World,
        options: RecordOptions,
    ) -> Result<Self, rerun::RecordingStreamError> {
        rec.log_static(
            "scene",
            &rerun::TextDocument::from_markdown(format!("```toml\n{scene_text}\n```")),
        )?;
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        send_blueprint(
            &rec,
            world.virtual_wall().is_some(),
            !world.fixtures().is_empty(),
        )?;
        if let Some(w) = world.virtual_wall() {
            log_virtual_wall(&rec, w)?;
        }
        log_fixtures(&rec, world.fixtures())?;
        let fulcrum_labels: Vec<String> = world
            .estimators()
            .fulcrum_labels()
            .map(str::to_owned)
            .collect();
        let tip_labels: Vec<String> = world.estimators().tip_labels().map(str::to_owned).collect();

        // Robot shapes from the URDF's collision geometry, each under its link's entity.
        let link_paths = log_robot_shapes(&rec, &world.arm().chain)?;
        // Series and their styles.
        let batch = series_styles(
            &rec,
            world,
            &fulcrum_labels,
            &tip_labels,
            options.batch_rows,
        )?;
        let has_wall = world.virtual_wall().is_some();
        let has_hand = world.has_hand();
        let dt = world.dt();
        let every_3d = ((1.0 / options.rate_3d_hz) / dt).round().max(1.0) as u64;
        let trail_len = ((options.trail_seconds * options.rate_3d_hz).round() as usize).max(2);
        Ok(Self {
            sink: Sink::new(rec, target),
            options,
            every_3d,
            batch,
            fulcrum_marks: EstimateMarks::new(
                "fulcrum",
                fulcrum_labels.iter().map(String::as_str),
                0.003,
            ),
            tip_marks: EstimateMarks::new("tip", tip_labels.iter().map(String::as_str), 0.002),
            fulcrum_labels,
            tip_labels,
            link_paths,
            trail: VecDeque::with_capacity(trail_len),
            trail_len,
            has_wall,
            has_hand,
        })
    }

    /// Records one step (call after [`World::step`]).
    pub fn record(&mut self, r: &StepReport, world: &World) -> Result<(), RecordError> {
        if r.step.is_multiple_of(self.options.series_every.max(1)) {
            self.push_series(r, world);
            if self.batch.full() {
                self.batch
                    .flush(&self.sink.rec)
                    .map_err(|e| rerun_err(&self.sink.target)(e))?;
            }
        }
        if r.step.is_multiple_of(self.every_3d) {
            self.log_3d(r, world)
                .map_err(|e| rerun_err(&self.sink.target)(e.to_string()))?;
        }
        Ok(())
    }

    fn push_series(&mut self, r: &StepReport, world: &World) {
        self.batch.row(r.step, r.t);
        let series = &mut self.batch.series;
        let bank = world.estimators();
        let mut k = 0;
        for o in bank.outputs() {
            series[k].values.push(
                o.fulcrum_world
                    .map_or(f64::NAN, |f| (f - r.truth.incision_world).norm()),
            );
            k += 1;
        }
        for (_, tip) in bank.tips() {
            series[k]
                .values
                .push(tip.map_or(f64::NAN, |t| (t - r.truth.tip_world).norm()));
            k += 1;
        }
        let ekf_std = bank
            .outputs()
            .iter()
            .find_map(|o| o.fulcrum_std)
            .unwrap_or(f64::NAN);
        let (alpha, beta) = alt_azimuth(&r.sample.dir_world);
        for v in [
            r.body_wall_force_world.norm(),
            r.body_wall_deflection,
            ekf_std,
            alpha,
            beta,
            r.insertion_depth,
        ] {
            series[k].values.push(v);
            k += 1;
        }
        if self.has_wall {
            let (t, e) = r.wall.map_or((f64::NAN, f64::NAN), |w| {
                (
                    w.true_penetration,
                    w.estimated_penetration.unwrap_or(f64::NAN),
                )
            });
            series[k].values.push(t);
            series[k + 1].values.push(e);
            k += 2;
        }
        if self.has_hand {
            series[k]
                .values
                .push(r.hand.map_or(f64::NAN, |h| h.force_world.norm()));
            k += 1;
        }
        for f in world.fixtures() {
            let report = f.report();
            series[k].values.push(report.true_penetration);
            series[k + 1]
                .values
                .push(report.estimated_penetration.unwrap_or(f64::NAN));
            k += 2;
        }
    }

    fn log_3d(&mut self, r: &StepReport, world: &World) -> Result<(), rerun::RecordingStreamError> {
        let rec = &self.sink.rec;
        rec.set_time_sequence("step", r.step as i64);
        rec.set_duration_secs("sim_time", r.t);
        for (path, pose) in self.link_paths.iter().zip(world.link_poses_world()) {
            let t = pose.translation.vector;
            let q = pose.rotation;
            rec.log(
                path.as_str(),
                &rerun::Transform3D::from_translation_rotation(
                    [t.x as f32, t.y as f32, t.z as f32],
                    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
                ),
            )?;
        }
        log_truth(rec, &r.truth, &mut self.trail, self.trail_len)?;
        let bank = world.estimators();
        self.fulcrum_marks
            .log(rec, bank.outputs().iter().map(|o| o.fulcrum_world))?;
        self.tip_marks.log(rec, bank.tips().map(|(_, t)| t))?;
        log_forces(rec, r)?;
        log_fixture_marks(rec, world, &r.truth)
    }

    /// Flushes every buffered series and waits until the sink has written them.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.flush()
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        self.batch
            .flush(&self.sink.rec)
            .map_err(|e| rerun_err(&self.sink.target)(e))?;
        self.sink.flush()
    }

    /// Labels recorded, fulcrum outputs then tips (for readers of the file).
    pub fn labels(&self) -> (&[String], &[String]) {
        (&self.fulcrum_labels, &self.tip_labels)
    }

    /// Where the recording goes.
    pub fn target(&self) -> &str {
        &self.sink.target
    }
}

/// The truth in 3D: the incision, the instrument, the true tip and its trail (`trail`, the
/// latest `trail_len` tips, takes this one).
fn log_truth(
    rec: &RecordingStream,
    truth: &Truth,
    trail: &mut VecDeque<Point3<f64>>,
    trail_len: usize,
) -> Result<(), rerun::RecordingStreamError> {
    log_truth_point(
        rec,
        "world/truth/incision",
        &truth.incision_world,
        0.004,
        [0, 0, 0],
        Some("incision"),
    )?;
    rec.log(
        "world/truth/instrument",
        &rerun::LineStrips3D::new([[p32(&truth.wrist_world), p32(&truth.tip_world)]])
            .with_radii([0.0025])
            .with_colors([rerun::Color::from_rgb(90, 90, 100)]),
    )?;
    if trail.len() == trail_len {
        trail.pop_front();
    }
    trail.push_back(truth.tip_world);
    let trail: Vec<[f32; 3]> = trail.iter().map(p32).collect();
    log_truth_point(
        rec,
        "world/truth/tip",
        &truth.tip_world,
        0.003,
        [0, 0, 0],
        Some("true tip"),
    )?;
    rec.log(
        "world/truth/tip_trail",
        &rerun::LineStrips3D::new([trail]).with_colors([rerun::Color::from_rgb(60, 60, 60)]),
    )?;
    Ok(())
}

/// The forces in 3D: the body wall's at the incision, the hand's and the virtual wall's at the
/// wrist.
fn log_forces(rec: &RecordingStream, r: &StepReport) -> Result<(), rerun::RecordingStreamError> {
    let truth = &r.truth;
    // The body-wall force, drawn at the incision, 5 cm per newton.
    let f = r.body_wall_force_world * 0.05;
    rec.log(
        "world/forces/body_wall",
        &rerun::Arrows3D::from_vectors([[f.x as f32, f.y as f32, f.z as f32]])
            .with_origins([p32(&truth.incision_world)])
            .with_colors([rerun::Color::from_rgb(220, 50, 50)]),
    )?;
    // The hand's force and the wall force the joints render, at the wrist, 5 cm per newton.
    if let Some(h) = &r.hand {
        rec.log(
            "world/forces/hand",
            &rerun::Arrows3D::from_vectors([arrow(&h.force_world)])
                .with_origins([p32(&truth.wrist_world)])
                .with_colors([rerun::Color::from_rgb(40, 120, 220)]),
        )?;
    }
    if let Some(w) = &r.wall {
        rec.log(
            "world/forces/virtual_wall",
            &rerun::Arrows3D::from_vectors([arrow(&w.haptic_force_world)])
                .with_origins([p32(&truth.wrist_world)])
                .with_colors([rerun::Color::from_rgb(240, 150, 30)]),
        )?;
    }
    Ok(())
}

/// Each fixture in 3D: the points it is rendered at and touched at, and its forces.
fn log_fixture_marks(
    rec: &RecordingStream,
    world: &World,
    truth: &Truth,
) -> Result<(), rerun::RecordingStreamError> {
    // Each fixture: the point of its surface nearest the tip (or shaft) it is rendered at,
    // and the force its rendering exerts at the wrist.
    for f in world.fixtures() {
        let name = entity_name(f.name());
        if let Some(c) = f.last_contact() {
            rec.log(
                format!("world/fixtures/{name}/nearest"),
                &rerun::Points3D::new([p32(&c.surface_world)])
                    .with_radii([0.002])
                    .with_colors([rerun::Color::from_rgb(200, 40, 40)]),
            )?;
        }
        // A shaft guard: the point of the estimated shaft deepest in it (or nearest it).
        if let Some(p) = f.last_shaft_point() {
            rec.log(
                format!("world/fixtures/{name}/shaft_nearest"),
                &rerun::Points3D::new([p32(p)])
                    .with_radii([0.002])
                    .with_colors([rerun::Color::from_rgb(240, 200, 40)]),
            )?;
        }
        // A collider: the true instrument's contact with it and the force it feels there.
        if let Some(c) = f.instrument_contact() {
            rec.log(
                format!("world/fixtures/{name}/instrument_contact"),
                &rerun::Points3D::new([p32(&c.point_world)])
                    .with_radii([if c.penetration > 0.0 { 0.003 } else { 0.0015 }])
                    .with_colors([rerun::Color::from_rgb(250, 110, 0)]),
            )?;
            rec.log(
                format!("world/forces/contacts/{name}"),
                &rerun::Arrows3D::from_vectors([arrow(&c.force_world)])
                    .with_origins([p32(&c.point_world)])
                    .with_colors([rerun::Color::from_rgb(250, 110, 0)]),
            )?;
        }
        rec.log(
            format!("world/forces/fixtures/{name}"),
            &rerun::Arrows3D::from_vectors([arrow(&f.report().haptic_force_world)])
                .with_origins([p32(&truth.wrist_world)])
                .with_colors([rerun::Color::from_rgb(200, 60, 160)]),
        )?;
    }
    Ok(())
}

/// A force as an arrow, 5 cm per newton.
fn arrow(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    let v = v * 0.05;
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The series' styles, in the order [`RrdRecorder`] pushes their values: the estimates' errors
/// (fulcrum outputs, then tips), the world's, the wall's and the hand's when the scene has them,
/// then each fixture's.
fn series_styles(
    rec: &RecordingStream,
    world: &World,
    fulcrum_labels: &[String],
    tip_labels: &[String],
    batch_rows: usize,
) -> Result<SeriesBatch, rerun::RecordingStreamError> {
    let mut batch = SeriesBatch::new(batch_rows);
    let mut style = |path: String, label: &str, rec: &RecordingStream| batch.add(rec, path, label);
    for l in fulcrum_labels {
        style(format!("errors/fulcrum/{}", entity_name(l)), l, rec)?;
    }
    for l in tip_labels {
        style(format!("errors/tip/{}", entity_name(l)), l, rec)?;
    }
    style("body_wall/force".into(), "body-wall force [N]", rec)?;
    style("body_wall/deflection".into(), "deflection [m]", rec)?;
    style("ekf/fulcrum_std".into(), "EKF fulcrum std [m]", rec)?;
    style("measurement/alpha".into(), "measured α [rad]", rec)?;
    style("measurement/beta".into(), "measured β [rad]", rec)?;
    style(
        "instrument/insertion_depth".into(),
        "insertion depth [m] (≤ 0: out of the body)",
        rec,
    )?;
    let has_wall = world.virtual_wall().is_some();
    let has_hand = world.has_hand();
    if has_wall {
        style("wall/penetration/true".into(), "truth", rec)?;
        style(
            "wall/penetration/estimated".into(),
            "estimate rendered at",
            rec,
        )?;
    }
    if has_hand {
        style("hand/force".into(), "hand force [N]", rec)?;
    }
    // The fixtures' series come after every other (their number varies by scene).
    for f in world.fixtures() {
        let name = entity_name(f.name());
        style(
            format!("fixtures/{name}/penetration/true"),
            &format!("{} truth", f.name()),
            rec,
        )?;
        style(
            format!("fixtures/{name}/penetration/estimated"),
            &format!("{} estimate rendered at", f.name()),
            rec,
        )?;
    }
    Ok(batch)
}

/// A recording observes a run: every step recorded, everything flushed when the run ends,
/// however it ends.
impl<E: From<RecordError>> Observer<E> for RrdRecorder {
    fn step(&mut self, report: &StepReport, world: &World) -> Result<Flow, E> {
        self.record(report, world)?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _outcome: &RunOutcome, _world: &World) -> Result<(), E> {
        Ok(self.flush()?)
    }
}

impl Drop for RrdRecorder {
    fn drop(&mut self) {
        // Keep what was recorded when a run is interrupted or fails.
        let _ = self.batch.flush(&self.sink.rec);
        let _ = self.sink.flush();
    }
}
