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

mod blueprint;
mod geometry;
mod scene;
mod series;
mod stream;

pub use scene::RrdRecorder;
pub use stream::StreamRecorder;

use nalgebra::Point3;
use rerun::RecordingStream;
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

/// The highest 3D rate a recording takes, Hz (the control loop runs at 1 kHz).
pub const MAX_RATE_3D_HZ: f64 = 10_000.0;

impl RecordOptions {
    /// Checks the rates and sizes (a 1e300 Hz 3D rate asked for a trail of 2^64 points).
    pub fn validate(&self) -> Result<(), RecordError> {
        let bad = |field: &'static str, value: String, requirement: &'static str| {
            Err(RecordError::Invalid {
                field,
                value,
                requirement,
            })
        };
        if !(self.rate_3d_hz > 0.0 && self.rate_3d_hz <= MAX_RATE_3D_HZ) {
            return bad(
                "rate_3d_hz",
                format!("{:e}", self.rate_3d_hz),
                "in (0, 10000] Hz",
            );
        }
        if !(1..=1_000_000).contains(&self.series_every) {
            return bad(
                "series_every",
                self.series_every.to_string(),
                "in [1, 1000000]",
            );
        }
        if !(1..=1_000_000).contains(&self.batch_rows) {
            return bad("batch_rows", self.batch_rows.to_string(), "in [1, 1000000]");
        }
        if !(self.trail_seconds >= 0.0 && self.trail_seconds <= 60.0) {
            return bad(
                "trail_seconds",
                format!("{:e}", self.trail_seconds),
                "in [0, 60] s",
            );
        }
        Ok(())
    }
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
    /// A recording option out of range.
    #[error("recording option {field} = {value} is invalid: it must be {requirement}")]
    Invalid {
        /// The option.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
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

/// Opens a recording stream named `name` to `target`; returns it and a description of the
/// target for error messages.
pub(crate) fn open(
    target: &RrdTarget,
    name: &str,
) -> Result<(RecordingStream, String), RecordError> {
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

/// How long the end of a recording waits for its sink (a file, a viewer), once: a `--connect` to
/// an address where nothing listens used to wait forever after the last step.
pub const FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(10);

/// A recording stream and where it goes, flushed within [`FLUSH_TIMEOUT`]. Once a flush has
/// failed the sink counts as stuck: no later flush waits again, and dropping it leaks the
/// stream instead of joining its sink thread (rerun's gRPC sender waits on the network forever
/// when no viewer answers); the process is ending then.
pub(crate) struct Sink {
    pub(crate) rec: RecordingStream,
    pub(crate) target: String,
    stuck: bool,
}

impl Sink {
    pub(crate) fn new(rec: RecordingStream, target: String) -> Self {
        Self {
            rec,
            target,
            stuck: false,
        }
    }

    /// Flushes within [`FLUSH_TIMEOUT`]; a timeout is an error naming the target.
    pub(crate) fn flush(&mut self) -> Result<(), RecordError> {
        let why = if self.stuck {
            "an earlier flush failed".to_string()
        } else {
            match self.rec.flush_with_timeout(FLUSH_TIMEOUT) {
                Ok(()) => return Ok(()),
                Err(e) => e.to_string(),
            }
        };
        self.stuck = true;
        Err(rerun_err(&self.target)(format!(
            "{why} (waited at most {} s: for a viewer, is it running and listening there?)",
            FLUSH_TIMEOUT.as_secs()
        )))
    }
}

impl Drop for Sink {
    fn drop(&mut self) {
        if self.stuck {
            std::mem::forget(self.rec.clone());
        }
    }
}

/// The series entity of a fulcrum or tip error (for readers).
pub fn error_entity(kind: &str, label: &str) -> String {
    format!("/errors/{kind}/{}", entity_name(label))
}

/// The recording file of a scene in `dir`.
pub fn rrd_path(dir: &Path, scene_name: &str) -> PathBuf {
    dir.join(format!("{scene_name}.rrd"))
}

pub(crate) fn rerun_err(target: &str) -> impl Fn(String) -> RecordError + '_ {
    move |message| RecordError::Rerun {
        target: target.to_owned(),
        message,
    }
}

pub(crate) fn p32(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}
