//! Per-step CSV traces: the truth, the measurement and every estimate. The measurement columns
//! are the ones `fulcrum estimate` reads, so a trace can be replayed through the estimators.

use crate::ExperimentError;
use crate::output::OutputOptions;
use crate::writers::{EstimateConfigFile, write_toml};
use fulcrum_estimation::{FulcrumOutput, Sample};
use fulcrum_record::{RecordOptions, RrdTarget, StreamRecorder};
use fulcrum_sim::EstimatorsConfig;
use nalgebra::Point3;
use std::path::Path;

pub use crate::writers::{MEASUREMENT_COLUMNS, RowWriter, xyz};

/// The per-step trace of a kinematic run: a CSV, and a rerun recording with `--rrd`.
pub struct TraceWriter {
    rows: RowWriter,
    rrd: Option<StreamRecorder>,
}

impl TraceWriter {
    /// Creates the trace with one column triple per fulcrum output label.
    pub fn create<'a>(
        path: &Path,
        labels: impl IntoIterator<Item = &'a str>,
    ) -> Result<Self, ExperimentError> {
        let mut header: Vec<String> = MEASUREMENT_COLUMNS.iter().map(|s| s.to_string()).collect();
        header.extend(xyz("true_p"));
        header.extend(xyz("true_f"));
        for l in labels {
            header.extend(xyz(l));
        }
        Ok(Self {
            rows: RowWriter::create(path, &header)?,
            rrd: None,
        })
    }

    /// The trace of the run `name` of an experiment writing to `out`: its sidecar TOML (the
    /// estimators and the run's parameters, for `fulcrum estimate`), the CSV, and with
    /// `out.rrd` the recording `runs/<name>.rrd`.
    pub fn for_run(
        out: &OutputOptions,
        name: &str,
        sidecar: &EstimateConfigFile,
        estimators: &EstimatorsConfig,
        dt: f64,
    ) -> Result<Self, ExperimentError> {
        let dir = out.runs_dir();
        let toml_path = dir.join(format!("{name}.toml"));
        write_toml(&toml_path, sidecar)?;
        let bank = estimators.build()?;
        let labels: Vec<String> = bank.fulcrum_labels().map(str::to_owned).collect();
        let mut trace = Self::create(
            &dir.join(format!("{name}.csv")),
            labels.iter().map(String::as_str),
        )?;
        if out.rrd {
            let text = ExperimentError::read_text(&toml_path)?;
            trace.rrd = Some(StreamRecorder::new(
                &RrdTarget::File(dir.join(format!("{name}.rrd"))),
                name,
                &text,
                &labels,
                estimators.instrument_length(),
                dt,
                RecordOptions::default(),
            )?);
        }
        Ok(trace)
    }

    /// One step: the sample as fed to the estimators, the truth, and the estimates after it.
    pub fn write(
        &mut self,
        sample: &Sample,
        p_true: &Point3<f64>,
        f_true: &Point3<f64>,
        outputs: &[FulcrumOutput],
    ) -> Result<(), ExperimentError> {
        let r = &mut self.rows;
        r.number(sample.t);
        sample.p_world.iter().for_each(|v| r.number(*v));
        sample.dir_world.iter().for_each(|v| r.number(*v));
        r.point(Some(p_true));
        r.point(Some(f_true));
        for o in outputs {
            r.point(o.fulcrum_world.as_ref());
        }
        r.end_row()?;
        if let Some(rec) = self.rrd.as_mut() {
            rec.record(sample, p_true, f_true, outputs)?;
        }
        Ok(())
    }

    /// Flushes to disk.
    pub fn flush(&mut self) -> Result<(), ExperimentError> {
        self.rows.flush()?;
        if let Some(rec) = self.rrd.as_mut() {
            rec.flush()?;
        }
        Ok(())
    }
}
