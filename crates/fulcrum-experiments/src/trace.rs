//! Per-step CSV traces: the truth, the measurement and every estimate. The measurement columns
//! are the ones `fulcrum estimate` reads, so a trace can be replayed through the estimators.

use crate::ExperimentError;
use crate::kinematic::KinematicSetup;
use crate::output::OutputOptions;
use crate::replay::{EstimateConfigFile, write_toml};
use fulcrum_estimation::{FulcrumOutput, Sample};
use fulcrum_record::{RecordOptions, RrdTarget, StreamRecorder};
use nalgebra::Point3;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Measurement columns of a stream, in order: time, wrist position, instrument direction.
pub const MEASUREMENT_COLUMNS: [&str; 7] = ["t", "p_x", "p_y", "p_z", "i_x", "i_y", "i_z"];

/// Writes CSV rows of f64 fields with the shortest representation that round-trips exactly;
/// a missing value is an empty field.
pub struct RowWriter {
    writer: csv::Writer<BufWriter<File>>,
    record: csv::ByteRecord,
    buf: ryu::Buffer,
    path: PathBuf,
}

impl RowWriter {
    /// Creates `path` and writes the header.
    pub fn create<S: AsRef<str>>(path: &Path, header: &[S]) -> Result<Self, ExperimentError> {
        let file = File::create(path).map_err(ExperimentError::io(path))?;
        let mut writer = csv::Writer::from_writer(BufWriter::new(file));
        writer
            .write_record(header.iter().map(|h| h.as_ref()))
            .map_err(ExperimentError::csv(path))?;
        Ok(Self {
            writer,
            record: csv::ByteRecord::new(),
            buf: ryu::Buffer::new(),
            path: path.to_owned(),
        })
    }

    /// Appends one number to the current row (NaN as an empty field).
    pub fn number(&mut self, v: f64) {
        if v.is_finite() {
            self.record.push_field(self.buf.format_finite(v).as_bytes());
        } else if v.is_nan() {
            self.record.push_field(b"");
        } else if v > 0.0 {
            self.record.push_field(b"inf");
        } else {
            self.record.push_field(b"-inf");
        }
    }

    /// Appends a point, or three empty fields.
    pub fn point(&mut self, p: Option<&Point3<f64>>) {
        match p {
            Some(p) => p.coords.iter().for_each(|v| self.number(*v)),
            None => (0..3).for_each(|_| self.record.push_field(b"")),
        }
    }

    /// Appends a text field.
    pub fn text(&mut self, s: &str) {
        self.record.push_field(s.as_bytes());
    }

    /// Ends the row.
    pub fn end_row(&mut self) -> Result<(), ExperimentError> {
        self.writer
            .write_byte_record(&self.record)
            .map_err(ExperimentError::csv(&self.path))?;
        self.record.clear();
        Ok(())
    }

    /// Flushes to disk.
    pub fn flush(&mut self) -> Result<(), ExperimentError> {
        self.writer.flush().map_err(ExperimentError::io(&self.path))
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RowWriter {
    fn drop(&mut self) {
        // Keep what was computed even when a run ends with an error.
        let _ = self.writer.flush();
    }
}

/// `name_x, name_y, name_z`.
pub fn xyz(name: &str) -> [String; 3] {
    [
        format!("{name}_x"),
        format!("{name}_y"),
        format!("{name}_z"),
    ]
}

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
        setup: &KinematicSetup,
    ) -> Result<Self, ExperimentError> {
        let dir = out.runs_dir();
        let toml_path = dir.join(format!("{name}.toml"));
        write_toml(&toml_path, sidecar)?;
        let bank = setup.estimators.build()?;
        let labels: Vec<String> = bank.fulcrum_labels().map(str::to_owned).collect();
        let mut trace = Self::create(
            &dir.join(format!("{name}.csv")),
            labels.iter().map(String::as_str),
        )?;
        if out.rrd {
            let text =
                std::fs::read_to_string(&toml_path).map_err(ExperimentError::io(&toml_path))?;
            trace.rrd = Some(StreamRecorder::new(
                &RrdTarget::File(dir.join(format!("{name}.rrd"))),
                name,
                &text,
                &labels,
                setup.estimators.instrument_length(),
                setup.dt,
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
