//! The parts both recorders share: scalar series buffered and sent in columns, and the 3D marks
//! of the estimates.

use crate::{entity_name, p32};
use fulcrum_sim::palette::color_for;
use nalgebra::Point3;
use rerun::{RecordingStream, TimeColumn};

/// One buffered scalar series.
pub(crate) struct Series {
    pub(crate) path: String,
    pub(crate) values: Vec<f64>,
}

/// Scalar series buffered step by step and sent in columns.
pub(crate) struct SeriesBatch {
    steps: Vec<i64>,
    times: Vec<f64>,
    pub(crate) series: Vec<Series>,
    batch_rows: usize,
}

impl SeriesBatch {
    pub(crate) fn new(batch_rows: usize) -> Self {
        Self {
            steps: Vec::with_capacity(batch_rows),
            times: Vec::with_capacity(batch_rows),
            series: Vec::new(),
            batch_rows,
        }
    }

    /// Adds a series at `path`, its line named `label` in the palette's colour of `label`.
    pub(crate) fn add(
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
    pub(crate) fn row(&mut self, step: u64, t: f64) {
        self.steps.push(step as i64);
        self.times.push(t);
    }

    pub(crate) fn full(&self) -> bool {
        self.steps.len() >= self.batch_rows
    }

    /// Sends the buffered rows as columns.
    pub(crate) fn flush(&mut self, rec: &RecordingStream) -> Result<(), String> {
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

/// One 3D point per estimate label, at entity paths and in colours computed once (the 3D frames
/// run at 50 Hz; formatting paths each frame was wasted work).
pub(crate) struct EstimateMarks {
    paths: Vec<String>,
    labels: Vec<String>,
    colors: Vec<rerun::Color>,
    radius: f32,
}

impl EstimateMarks {
    /// Marks under `world/estimates/<kind>/<label>`.
    pub(crate) fn new<'a>(
        kind: &str,
        labels: impl IntoIterator<Item = &'a str>,
        radius: f32,
    ) -> Self {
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
    pub(crate) fn log(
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

/// Logs one marked point of the truth (incision, fulcrum, tip, wrist): `radius` m, grey level
/// `rgb`, with an optional label.
pub(crate) fn log_truth_point(
    rec: &RecordingStream,
    path: &str,
    p: &Point3<f64>,
    radius: f32,
    rgb: [u8; 3],
    label: Option<&str>,
) -> Result<(), rerun::RecordingStreamError> {
    let points = rerun::Points3D::new([p32(p)])
        .with_radii([radius])
        .with_colors([rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2])]);
    match label {
        Some(l) => rec.log(path, &points.with_labels([l])),
        None => rec.log(path, &points),
    }
}
