//! # fulcrum-record
//!
//! Rerun recordings of a simulated scene: the 3D world (robot links with their URDF shapes, the
//! instrument, the true incision, every estimator's fulcrum and tip, the true tip and its trail,
//! the virtual wall's plane, the body-wall force, the hand's force and the wall force rendered at
//! the wrist) and 1 kHz time series (fulcrum and tip error per estimator, body-wall force and
//! deflection, true and estimated wall penetration, hand force, the EKF's fulcrum standard
//! deviation, the measured direction's angles).
//!
//! Time series are buffered and sent in columns (`send_columns`, a batch every
//! [`RecordOptions::batch_rows`] steps): row logging costs tens of µs per step. 3D is logged at a
//! lower rate ([`RecordOptions::rate_3d_hz`]). Timelines: `step` (sequence) and `sim_time`
//! (duration from the step count, never accumulated). The scene's TOML is logged as a static text
//! document so that a recording explains itself.
//!
//! Dropping a [`RrdRecorder`] flushes everything recorded so far: an interrupted or failed run
//! leaves a valid file.

mod stream;

pub use stream::StreamRecorder;

use fulcrum_estimation::alt_azimuth;
use fulcrum_sim::palette::color_for;
use fulcrum_sim::robot::read_urdf;
use fulcrum_sim::run::{Flow, Observer, RunOutcome};
use fulcrum_sim::world::{StepReport, World};
use nalgebra::Point3;
use rerun::{RecordingStream, TimeColumn};
use std::collections::VecDeque;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq)]
pub enum RrdTarget {
    /// A `.rrd` file (headless; always works).
    File(PathBuf),
    /// A viewer spawned as a child process (`rerun` must be on the `PATH`).
    Spawn,
    /// A running viewer at this gRPC URL (default: the viewer's default address).
    Connect(Option<String>),
}

/// What is recorded, and how often.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordOptions {
    /// Rate of the 3D scene, Hz (default: 50).
    pub rate_3d_hz: f64,
    /// Record the time series every this many steps (default: 1, full rate).
    pub series_every: u64,
    /// Steps buffered per `send_columns` batch (default: 1000).
    pub batch_rows: usize,
    /// Length of the true tip's trail, s (default: 2).
    pub trail_seconds: f64,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            rate_3d_hz: 50.0,
            series_every: 1,
            batch_rows: 1000,
            trail_seconds: 2.0,
        }
    }
}

/// A recording that could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The rerun SDK refused (file not writable, no viewer to spawn or connect to, …).
    #[error("{target}: {message}")]
    Rerun {
        /// The file or viewer.
        target: String,
        /// The SDK's message.
        message: String,
    },
}

/// Entity path part for a label (`ekf+refined` → `ekf_refined`).
pub fn entity_name(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// One buffered scalar series.
struct Series {
    path: String,
    values: Vec<f64>,
}

/// Scalar series buffered step by step and sent in columns.
struct SeriesBatch {
    steps: Vec<i64>,
    times: Vec<f64>,
    series: Vec<Series>,
    batch_rows: usize,
}

impl SeriesBatch {
    fn new(batch_rows: usize) -> Self {
        Self {
            steps: Vec::with_capacity(batch_rows),
            times: Vec::with_capacity(batch_rows),
            series: Vec::new(),
            batch_rows,
        }
    }

    /// Adds a series at `path`, its line named `label` in the palette's colour of `label`.
    fn add(
        &mut self,
        rec: &RecordingStream,
        path: String,
        label: &str,
    ) -> Result<(), rerun::RecordingStreamError> {
        let [r, g, b] = color_for(label);
        rec.log_static(
            path.as_str(),
            &rerun::SeriesLines::new()
                .with_colors([rerun::Color::from_rgb(r, g, b)])
                .with_names([label]),
        )?;
        self.series.push(Series {
            path,
            values: Vec::new(),
        });
        Ok(())
    }

    /// Starts a row at `step` and time `t` (from the step count, never accumulated).
    fn row(&mut self, step: u64, t: f64) {
        self.steps.push(step as i64);
        self.times.push(t);
    }

    fn full(&self) -> bool {
        self.steps.len() >= self.batch_rows
    }

    /// Sends the buffered rows as columns.
    fn flush(&mut self, rec: &RecordingStream) -> Result<(), String> {
        if self.steps.is_empty() {
            return Ok(());
        }
        let steps = std::mem::take(&mut self.steps);
        let times = std::mem::take(&mut self.times);
        for s in &mut self.series {
            let values = std::mem::take(&mut s.values);
            let columns = rerun::Scalars::update_fields()
                .with_scalars(values)
                .columns_of_unit_batches()
                .map_err(|e| e.to_string())?;
            rec.send_columns(
                s.path.as_str(),
                [
                    TimeColumn::new_sequence("step", steps.iter().copied()),
                    TimeColumn::new_duration_secs("sim_time", times.iter().copied()),
                ],
                columns,
            )
            .map_err(|e| e.to_string())?;
        }
        self.steps = Vec::with_capacity(self.batch_rows);
        self.times = Vec::with_capacity(self.batch_rows);
        Ok(())
    }
}

/// The time panel of every recording: simulated time, following the newest data (a finished
/// file opens at its end; a live stream stays at the present).
fn time_panel() -> rerun::blueprint::TimePanel {
    rerun::blueprint::TimePanel::new()
        .with_timeline("sim_time")
        .with_play_state(rerun::blueprint::components::PlayState::Following)
}

/// One 3D point per estimate label, at entity paths and in colours computed once (the 3D frames
/// run at 50 Hz; formatting paths each frame was wasted work).
struct EstimateMarks {
    paths: Vec<String>,
    labels: Vec<String>,
    colors: Vec<rerun::Color>,
    radius: f32,
}

impl EstimateMarks {
    /// Marks under `world/estimates/<kind>/<label>`.
    fn new<'a>(kind: &str, labels: impl IntoIterator<Item = &'a str>, radius: f32) -> Self {
        let labels: Vec<String> = labels.into_iter().map(str::to_owned).collect();
        Self {
            paths: labels
                .iter()
                .map(|l| format!("world/estimates/{kind}/{}", entity_name(l)))
                .collect(),
            colors: labels
                .iter()
                .map(|l| {
                    let [r, g, b] = color_for(l);
                    rerun::Color::from_rgb(r, g, b)
                })
                .collect(),
            labels,
            radius,
        }
    }

    /// Logs each point that exists, in label order.
    fn log(
        &self,
        rec: &RecordingStream,
        points: impl IntoIterator<Item = Option<Point3<f64>>>,
    ) -> Result<(), rerun::RecordingStreamError> {
        for (k, p) in points.into_iter().enumerate() {
            if let (Some(p), Some(path)) = (p, self.paths.get(k)) {
                rec.log(
                    path.as_str(),
                    &rerun::Points3D::new([p32(&p)])
                        .with_radii([self.radius])
                        .with_colors([self.colors[k]])
                        .with_labels([self.labels[k].as_str()]),
                )?;
            }
        }
        Ok(())
    }
}

/// Opens a recording stream named `name` to `target`; returns it and a description of the
/// target for error messages.
fn open(target: &RrdTarget, name: &str) -> Result<(RecordingStream, String), RecordError> {
    let builder = rerun::RecordingStreamBuilder::new("fulcrum").recording_name(name);
    let (rec, target_name) = match target {
        RrdTarget::File(path) => (builder.save(path), path.display().to_string()),
        RrdTarget::Spawn => (builder.spawn(), "rerun viewer (spawn)".to_string()),
        RrdTarget::Connect(url) => match url {
            Some(u) => (builder.connect_grpc_opts(u.clone()), u.clone()),
            None => (
                builder.connect_grpc(),
                "rerun viewer (default address)".to_string(),
            ),
        },
    };
    let rec = rec.map_err(|e| rerun_err(&target_name)(e.to_string()))?;
    Ok((rec, target_name))
}

/// Records a [`World`] run into rerun.
pub struct RrdRecorder {
    rec: RecordingStream,
    target: String,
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

fn rerun_err(target: &str) -> impl Fn(String) -> RecordError + '_ {
    move |message| RecordError::Rerun {
        target: target.to_owned(),
        message,
    }
}

fn p32(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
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
        // Default layout: the 3D view beside the error plots.
        {
            use rerun::blueprint::{
                Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TimeSeriesView, Vertical,
            };
            let mut plots = vec![
                TimeSeriesView::new("fulcrum error [m]")
                    .with_origin("/errors/fulcrum")
                    .into(),
                TimeSeriesView::new("tip error [m]")
                    .with_origin("/errors/tip")
                    .into(),
                TimeSeriesView::new("body wall")
                    .with_origin("/body_wall")
                    .into(),
            ];
            if world.virtual_wall().is_some() {
                plots.push(
                    TimeSeriesView::new("virtual wall penetration [m]")
                        .with_origin("/wall")
                        .into(),
                );
            }
            Blueprint::new(Horizontal::new([
                Spatial3DView::new("3D").with_origin("/world").into(),
                Vertical::new(plots).into(),
            ]))
            .with_time_panel(time_panel())
            .send(&rec, BlueprintActivation::default())?;
        }
        // The virtual wall: a 50 cm square, 1 mm thick, on its plane.
        if let Some(w) = world.virtual_wall() {
            let q = nalgebra::UnitQuaternion::rotation_between(
                &nalgebra::Vector3::z(),
                &w.normal_world,
            )
            .unwrap_or_else(|| {
                nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), PI)
            });
            rec.log_static(
                "world/virtual_wall",
                &rerun::Transform3D::from_translation_rotation(
                    p32(&w.point_world),
                    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
                ),
            )?;
            rec.log_static(
                "world/virtual_wall",
                &rerun::Boxes3D::from_half_sizes([[0.25f32, 0.25, 0.0005]])
                    .with_colors([rerun::Color::from_unmultiplied_rgba(80, 160, 220, 90)])
                    .with_labels(["virtual wall"]),
            )?;
        }
        let fulcrum_labels: Vec<String> = world
            .estimators()
            .fulcrum_labels()
            .map(str::to_owned)
            .collect();
        let tip_labels: Vec<String> = world.estimators().tip_labels().map(str::to_owned).collect();

        // Robot shapes from the URDF's collision geometry, each under its link's entity.
        let chain = &world.arm().chain;
        let link_paths: Vec<String> = chain
            .links
            .iter()
            .map(|l| format!("world/robot/{}", entity_name(&l.name)))
            .collect();
        if let Ok(robot) = read_urdf(&chain.source) {
            use rerun::external::glam;
            for (path, link) in link_paths.iter().zip(&chain.links) {
                let Some(urdf_link) = robot.links.iter().find(|l| l.name == link.name) else {
                    continue;
                };
                for (k, c) in urdf_link.collision.iter().enumerate() {
                    let [x, y, z] = c.origin.xyz.0;
                    let [r, p, yw] = c.origin.rpy.0;
                    let q = nalgebra::UnitQuaternion::from_euler_angles(r, p, yw);
                    let shape_path = format!("{path}/shape_{k}");
                    use fulcrum_sim::robot::urdf_rs::Geometry;
                    let mut pose = rerun::Transform3D::from_translation_rotation(
                        [x as f32, y as f32, z as f32],
                        rerun::Quaternion::from_xyzw([
                            q.i as f32, q.j as f32, q.k as f32, q.w as f32,
                        ]),
                    );
                    if let Geometry::Mesh { scale: Some(s), .. } = &c.geometry {
                        pose = pose.with_scale([s.0[0] as f32, s.0[1] as f32, s.0[2] as f32]);
                    }
                    rec.log_static(shape_path.as_str(), &pose)?;
                    let grey = rerun::Color::from_rgb(170, 170, 180);
                    match &c.geometry {
                        Geometry::Mesh { filename, .. } => {
                            // A mesh file rerun reads (glTF/GLB, OBJ, STL); a missing or
                            // unreadable one is a warning in the recording, not a failed run.
                            let found = mesh_path(&chain.source, filename);
                            match found.as_deref().map(rerun::Asset3D::from_file_path) {
                                Some(Ok(asset)) => rec.log_static(shape_path.as_str(), &asset)?,
                                other => {
                                    let why = match other {
                                        Some(Err(e)) => e.to_string(),
                                        _ => "not found".to_string(),
                                    };
                                    rec.log_static(
                                        "warnings",
                                        &rerun::TextLog::new(format!(
                                            "{}: link `{}`: mesh {filename}: {why}",
                                            chain.source.display(),
                                            link.name
                                        ))
                                        .with_level(rerun::TextLogLevel::WARN),
                                    )?
                                }
                            }
                        }
                        Geometry::Box { size } => rec.log_static(
                            shape_path.as_str(),
                            &rerun::Boxes3D::from_half_sizes([glam::Vec3::new(
                                size.0[0] as f32 / 2.0,
                                size.0[1] as f32 / 2.0,
                                size.0[2] as f32 / 2.0,
                            )])
                            .with_colors([grey]),
                        )?,
                        Geometry::Cylinder { radius, length } => rec.log_static(
                            shape_path.as_str(),
                            &rerun::Cylinders3D::from_lengths_and_radii(
                                [*length as f32],
                                [*radius as f32],
                            )
                            .with_colors([grey]),
                        )?,
                        Geometry::Sphere { radius } => rec.log_static(
                            shape_path.as_str(),
                            &rerun::Points3D::new([[0.0f32; 3]])
                                .with_radii([*radius as f32])
                                .with_colors([grey]),
                        )?,
                        _ => {}
                    }
                }
            }
        }

        // Series and their styles.
        let mut batch = SeriesBatch::new(options.batch_rows);
        let mut style =
            |path: String, label: &str, rec: &RecordingStream| batch.add(rec, path, label);
        for l in &fulcrum_labels {
            style(format!("errors/fulcrum/{}", entity_name(l)), l, &rec)?;
        }
        for l in &tip_labels {
            style(format!("errors/tip/{}", entity_name(l)), l, &rec)?;
        }
        style("body_wall/force".into(), "body-wall force [N]", &rec)?;
        style("body_wall/deflection".into(), "deflection [m]", &rec)?;
        style("ekf/fulcrum_std".into(), "EKF fulcrum std [m]", &rec)?;
        style("measurement/alpha".into(), "measured α [rad]", &rec)?;
        style("measurement/beta".into(), "measured β [rad]", &rec)?;
        let has_wall = world.virtual_wall().is_some();
        let has_hand = world.has_hand();
        if has_wall {
            style("wall/penetration/true".into(), "truth", &rec)?;
            style(
                "wall/penetration/estimated".into(),
                "estimate rendered at",
                &rec,
            )?;
        }
        if has_hand {
            style("hand/force".into(), "hand force [N]", &rec)?;
        }
        let dt = world.dt();
        let every_3d = ((1.0 / options.rate_3d_hz) / dt).round().max(1.0) as u64;
        let trail_len = ((options.trail_seconds * options.rate_3d_hz).round() as usize).max(2);
        Ok(Self {
            rec,
            target,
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
                    .flush(&self.rec)
                    .map_err(|e| rerun_err(&self.target)(e))?;
            }
        }
        if r.step.is_multiple_of(self.every_3d) {
            self.log_3d(r, world)
                .map_err(|e| rerun_err(&self.target)(e.to_string()))?;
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
        }
    }

    fn log_3d(&mut self, r: &StepReport, world: &World) -> Result<(), rerun::RecordingStreamError> {
        let rec = &self.rec;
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
        let truth = &r.truth;
        rec.log(
            "world/truth/incision",
            &rerun::Points3D::new([p32(&truth.incision_world)])
                .with_radii([0.004])
                .with_colors([rerun::Color::from_rgb(0, 0, 0)])
                .with_labels(["incision"]),
        )?;
        rec.log(
            "world/truth/instrument",
            &rerun::LineStrips3D::new([[p32(&truth.wrist_world), p32(&truth.tip_world)]])
                .with_radii([0.0025])
                .with_colors([rerun::Color::from_rgb(90, 90, 100)]),
        )?;
        if self.trail.len() == self.trail_len {
            self.trail.pop_front();
        }
        self.trail.push_back(truth.tip_world);
        let trail: Vec<[f32; 3]> = self.trail.iter().map(p32).collect();
        rec.log(
            "world/truth/tip",
            &rerun::Points3D::new([p32(&truth.tip_world)])
                .with_radii([0.003])
                .with_colors([rerun::Color::from_rgb(0, 0, 0)])
                .with_labels(["true tip"]),
        )?;
        rec.log(
            "world/truth/tip_trail",
            &rerun::LineStrips3D::new([trail]).with_colors([rerun::Color::from_rgb(60, 60, 60)]),
        )?;
        let bank = world.estimators();
        self.fulcrum_marks
            .log(rec, bank.outputs().iter().map(|o| o.fulcrum_world))?;
        self.tip_marks.log(rec, bank.tips().map(|(_, t)| t))?;
        // The body-wall force, drawn at the incision, 5 cm per newton.
        let f = r.body_wall_force_world * 0.05;
        rec.log(
            "world/forces/body_wall",
            &rerun::Arrows3D::from_vectors([[f.x as f32, f.y as f32, f.z as f32]])
                .with_origins([p32(&truth.incision_world)])
                .with_colors([rerun::Color::from_rgb(220, 50, 50)]),
        )?;
        // The hand's force and the wall force the joints render, at the wrist, 5 cm per newton.
        let arrow = |v: &nalgebra::Vector3<f64>| {
            let v = v * 0.05;
            [v.x as f32, v.y as f32, v.z as f32]
        };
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

    /// Flushes every buffered series and waits until the sink has written them.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.flush()
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        self.batch
            .flush(&self.rec)
            .map_err(|e| rerun_err(&self.target)(e))?;
        self.rec
            .flush_blocking()
            .map_err(|e| rerun_err(&self.target)(e.to_string()))
    }

    /// Labels recorded, fulcrum outputs then tips (for readers of the file).
    pub fn labels(&self) -> (&[String], &[String]) {
        (&self.fulcrum_labels, &self.tip_labels)
    }

    /// Where the recording goes.
    pub fn target(&self) -> &str {
        &self.target
    }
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
        let _ = self.batch.flush(&self.rec);
        let _ = self.rec.flush_blocking();
    }
}

/// Where a URDF mesh `filename` is on disk: absolute or `file://` paths as they are; relative ones
/// and `package://<package>/rest` against the URDF's folder (and its parent, the usual layout of
/// a robot description package). `None` when no candidate exists.
fn mesh_path(urdf: &Path, filename: &str) -> Option<PathBuf> {
    let dir = urdf.parent().unwrap_or_else(|| Path::new("."));
    let rest = filename.strip_prefix("file://").unwrap_or(filename);
    let candidates: Vec<PathBuf> = match rest.strip_prefix("package://") {
        Some(p) => {
            let inside = p.split_once('/').map_or(p, |(_, r)| r);
            vec![dir.join(inside), dir.join("..").join(inside)]
        }
        None if Path::new(rest).is_absolute() => vec![PathBuf::from(rest)],
        None => vec![dir.join(rest)],
    };
    candidates.into_iter().find(|c| c.is_file())
}

/// The series entity of a fulcrum or tip error (for readers).
pub fn error_entity(kind: &str, label: &str) -> String {
    format!("/errors/{kind}/{}", entity_name(label))
}

/// The recording file of a scene in `dir`.
pub fn rrd_path(dir: &Path, scene_name: &str) -> PathBuf {
    dir.join(format!("{scene_name}.rrd"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_paths_resolve_relative_package_and_file_urls() {
        let dir = tempfile::tempdir().expect("tmp");
        let urdf = dir.path().join("urdf/robot.urdf");
        std::fs::create_dir_all(dir.path().join("urdf/meshes")).expect("mkdir");
        std::fs::create_dir_all(dir.path().join("meshes")).expect("mkdir");
        let near = dir.path().join("urdf/meshes/a.stl");
        let up = dir.path().join("meshes/b.stl");
        std::fs::write(&near, "solid a\nendsolid a\n").expect("write");
        std::fs::write(&up, "solid b\nendsolid b\n").expect("write");
        assert_eq!(
            mesh_path(&urdf, "meshes/a.stl").as_deref(),
            Some(near.as_path())
        );
        assert_eq!(
            mesh_path(&urdf, "package://robot_description/meshes/a.stl").as_deref(),
            Some(near.as_path())
        );
        let via_parent = mesh_path(&urdf, "package://robot_description/meshes/b.stl")
            .expect("found in the parent");
        assert_eq!(
            via_parent.canonicalize().expect("exists"),
            up.canonicalize().expect("exists")
        );
        let abs = format!("file://{}", up.display());
        assert_eq!(mesh_path(&urdf, &abs).as_deref(), Some(up.as_path()));
        assert_eq!(mesh_path(&urdf, "meshes/missing.stl"), None);
    }
}
