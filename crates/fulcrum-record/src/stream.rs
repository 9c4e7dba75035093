//! Recordings of kinematic runs (the paper's Sec. V-A experiments): no robot, only the wrist,
//! the measured instrument axis, the true fulcrum and every estimate.

use crate::blueprint::time_panel;
use crate::series::{EstimateMarks, SeriesBatch, log_truth_point};
use crate::{RecordError, RecordOptions, RrdTarget, Sink, entity_name, open, p32, rerun_err};
use fulcrum_estimation::{FulcrumOutput, Sample, alt_azimuth};
use nalgebra::{Point3, Vector3};
use rerun::RecordingStream;

/// Records a measurement stream and the estimates after each sample.
pub struct StreamRecorder {
    sink: Sink,
    batch: SeriesBatch,
    every_3d: u64,
    instrument_length: f64,
    step: u64,
    marks: EstimateMarks,
}

impl StreamRecorder {
    /// Opens a recording named `name` with the fulcrum outputs `labels` (bank order), logs
    /// `description` (the run's parameters) as a static text document.
    pub fn new(
        target: &RrdTarget,
        name: &str,
        description: &str,
        labels: &[String],
        instrument_length: f64,
        dt: f64,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        options.validate()?;
        let (rec, target_name) = open(target, name)?;
        let mut batch = SeriesBatch::new(options.batch_rows);
        let setup = |rec: &RecordingStream,
                     batch: &mut SeriesBatch|
         -> Result<(), rerun::RecordingStreamError> {
            rec.log_static(
                "run",
                &rerun::TextDocument::from_markdown(format!("```toml\n{description}\n```")),
            )?;
            rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
            {
                use rerun::blueprint::{
                    Blueprint, BlueprintActivation, Horizontal, Spatial3DView, TimeSeriesView,
                };
                Blueprint::new(Horizontal::new([
                    Spatial3DView::new("3D").with_origin("/world").into(),
                    TimeSeriesView::new("fulcrum error [m]")
                        .with_origin("/errors/fulcrum")
                        .into(),
                ]))
                .with_time_panel(time_panel())
                .send(rec, BlueprintActivation::default())?;
            }
            for l in labels {
                batch.add(rec, format!("errors/fulcrum/{}", entity_name(l)), l)?;
            }
            batch.add(rec, "measurement/alpha".into(), "measured α [rad]")?;
            batch.add(rec, "measurement/beta".into(), "measured β [rad]")?;
            Ok(())
        };
        setup(&rec, &mut batch).map_err(|e| rerun_err(&target_name)(e.to_string()))?;
        let every_3d = ((1.0 / options.rate_3d_hz) / dt).round().max(1.0) as u64;
        Ok(Self {
            sink: Sink::new(rec, target_name),
            batch,
            every_3d,
            instrument_length,
            step: 0,
            marks: EstimateMarks::new("fulcrum", labels.iter().map(String::as_str), 0.003),
        })
    }

    /// Records one step: the sample fed to the estimators, the true wrist and fulcrum, the
    /// estimates after it. Steps are numbered from 0 by call; time is the sample's.
    pub fn record(
        &mut self,
        sample: &Sample,
        p_true: &Point3<f64>,
        f_true: &Point3<f64>,
        outputs: &[FulcrumOutput],
    ) -> Result<(), RecordError> {
        let step = self.step;
        self.step += 1;
        self.batch.row(step, sample.t);
        let mut k = 0;
        for o in outputs {
            self.batch.series[k]
                .values
                .push(o.fulcrum_world.map_or(f64::NAN, |f| (f - f_true).norm()));
            k += 1;
        }
        let (alpha, beta) = alt_azimuth(&sample.dir_world);
        self.batch.series[k].values.push(alpha);
        self.batch.series[k + 1].values.push(beta);
        if self.batch.full() {
            self.batch
                .flush(&self.sink.rec)
                .map_err(|e| rerun_err(&self.sink.target)(e))?;
        }
        if step.is_multiple_of(self.every_3d) {
            self.log_3d(step, sample, p_true, f_true, outputs)
                .map_err(|e| rerun_err(&self.sink.target)(e.to_string()))?;
        }
        Ok(())
    }

    fn log_3d(
        &self,
        step: u64,
        sample: &Sample,
        p_true: &Point3<f64>,
        f_true: &Point3<f64>,
        outputs: &[FulcrumOutput],
    ) -> Result<(), rerun::RecordingStreamError> {
        let rec = &self.sink.rec;
        rec.set_time_sequence("step", step as i64);
        rec.set_duration_secs("sim_time", sample.t);
        log_truth_point(
            rec,
            "world/truth/fulcrum",
            f_true,
            0.004,
            [0, 0, 0],
            Some("fulcrum"),
        )?;
        log_truth_point(rec, "world/truth/wrist", p_true, 0.004, [90, 90, 100], None)?;
        let d = Vector3::from(sample.dir_world);
        if d.iter().all(|v| v.is_finite()) {
            let p = Point3::from(sample.p_world);
            rec.log(
                "world/measured/instrument",
                &rerun::LineStrips3D::new([[p32(&p), p32(&(p + d * self.instrument_length))]])
                    .with_radii([0.0015])
                    .with_colors([rerun::Color::from_rgb(127, 127, 127)]),
            )?;
        }
        self.marks.log(rec, outputs.iter().map(|o| o.fulcrum_world))
    }

    /// Flushes everything and waits until the sink has written it.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.batch
            .flush(&self.sink.rec)
            .map_err(|e| rerun_err(&self.sink.target)(e))?;
        self.sink.flush()
    }
}

impl Drop for StreamRecorder {
    fn drop(&mut self) {
        // Keep what was recorded when a run is interrupted or fails.
        let _ = self.batch.flush(&self.sink.rec);
        let _ = self.sink.flush();
    }
}
