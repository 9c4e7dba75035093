//! A recorded hand: a CSV of time and either the force on the handle or a handle target (pulled
//! by an impedance), held from each row's time to the next. The hand files `fulcrum run` writes
//! (`<scene>-hand.csv`) are such recordings: replaying one reproduces the run.

use super::{HandAction, HandAgent, HandPhase, Impedance, Perception, StopLatch, StopReason};
use nalgebra::{Point3, Vector3};
use std::path::{Path, PathBuf};

/// A replay file that cannot be used: names the file, the line, the column and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// Reading failed.
    #[error("{path}: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The header lacks the columns a replay needs.
    #[error(
        "{path}: the header needs `t` and either `force_x,force_y,force_z` or `target_x,target_y,target_z` (found: {found})"
    )]
    Columns {
        /// The file.
        path: PathBuf,
        /// The header found.
        found: String,
    },
    /// A value that is not a finite number, or a time that does not increase.
    #[error("{path}:{line}: {column} = `{value}` is invalid: it must be {requirement}")]
    Value {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// The column.
        column: String,
        /// The text found.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
    /// Target mode without an impedance to pull the handle with.
    #[error("{path}: a target recording needs the hand's stiffness and damping")]
    NoImpedance {
        /// The file.
        path: PathBuf,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Force,
    Target(Impedance),
}

/// A hand replaying a recording.
#[derive(Debug, Clone)]
pub struct ReplayHand {
    times: Vec<f64>,
    values: Vec<Vector3<f64>>,
    phases: Vec<HandPhase>,
    mode: Mode,
    next: usize,
    stopped: StopLatch,
    /// The time the recorded run was cut short at (a last row of phase `end`): no step from it.
    end: Option<f64>,
}

/// The phase of the row [`ReplayHand`] reads as the end of a run that was cut short (an
/// interrupt): the replay stops before the step starting at its time, as that run did.
pub const END_PHASE: &str = "end";

/// Tolerance on row times: a row written for the step starting at `k·dt` applies to it even if
/// the file was written with fewer digits.
const TIME_EPS: f64 = 1e-9;

/// Where a replay file's columns are, and what its three value columns hold.
struct Layout {
    t: usize,
    xyz: [usize; 3],
    phase: Option<usize>,
    mode: Mode,
}

/// A [`ReplayError::Read`] about `path`.
fn read_error(path: &Path, e: &dyn std::fmt::Display) -> ReplayError {
    ReplayError::Read {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// The columns of a replay file's `header`: `t`, the force's or the target's (a target
/// recording is pulled by `impedance`, required for one) and the optional `phase`.
fn layout(
    path: &Path,
    header: &csv::StringRecord,
    impedance: Option<Impedance>,
) -> Result<Layout, ReplayError> {
    let read = |e: &dyn std::fmt::Display| read_error(path, e);
    let names: Vec<&str> = header.iter().collect();
    // Each column at most once (which one would be replayed?).
    let col =
        |name: &str| crate::body_wall::record::column_once(&names, name).map_err(|m| read(&m));
    let columns = |prefix: &str| -> Result<Option<[usize; 3]>, ReplayError> {
        Ok(
            match (
                col(&format!("{prefix}_x"))?,
                col(&format!("{prefix}_y"))?,
                col(&format!("{prefix}_z"))?,
            ) {
                (Some(x), Some(y), Some(z)) => Some([x, y, z]),
                _ => None,
            },
        )
    };
    let no_columns = || ReplayError::Columns {
        path: path.to_owned(),
        found: names.join(","),
    };
    let t_col = col("t")?.ok_or_else(no_columns)?;
    let (force, target) = (columns("force")?, columns("target")?);
    if force.is_some() && target.is_some() {
        return Err(read(&format!(
            "both force_x,force_y,force_z and target_x,target_y,target_z (the header has: {}): which one to replay is ambiguous",
            names.join(",")
        )));
    }
    let (mode, xyz) = if let Some(c) = force {
        (Mode::Force, c)
    } else if let Some(c) = target {
        let imp = impedance.ok_or_else(|| ReplayError::NoImpedance {
            path: path.to_owned(),
        })?;
        (Mode::Target(imp), c)
    } else {
        return Err(no_columns());
    };
    let phase_col = col("phase")?;
    Ok(Layout {
        t: t_col,
        xyz,
        phase: phase_col,
        mode,
    })
}

/// The finite number in column `c` of `record` (at `line` of `path`, under `header`).
fn parse_number(
    path: &Path,
    header: &csv::StringRecord,
    record: &csv::StringRecord,
    line: u64,
    c: usize,
) -> Result<f64, ReplayError> {
    let text = record.get(c).unwrap_or("");
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(ReplayError::Value {
            path: path.to_owned(),
            line,
            column: header.get(c).unwrap_or("?").to_owned(),
            value: crate::body_wall::record::shown(text),
            requirement: "a finite number",
        }),
    }
}

/// The hand's phase of a row, from its `phase` text (external when none is named).
fn phase_of(text: Option<&str>) -> HandPhase {
    match text {
        Some("warmup") => HandPhase::Warmup,
        Some("approach") => HandPhase::Approach,
        Some("settle") => HandPhase::Settle,
        Some("slide") => HandPhase::Slide,
        _ => HandPhase::External,
    }
}

impl ReplayHand {
    /// Reads `path`. A target recording is pulled by `impedance` (required for one).
    pub fn from_csv(path: &Path, impedance: Option<Impedance>) -> Result<Self, ReplayError> {
        let read = |e: &dyn std::fmt::Display| read_error(path, e);
        let bytes =
            crate::input::read_bytes(path, crate::input::TABLE_CAP).map_err(|e| read(&e))?;
        let mut reader = csv::Reader::from_reader(&bytes[..]);
        let header = reader.headers().map_err(|e| read(&e))?.clone();
        let Layout {
            t: t_col,
            xyz,
            phase: phase_col,
            mode,
        } = layout(path, &header, impedance)?;
        let (mut times, mut values, mut phases) = (Vec::new(), Vec::new(), Vec::new());
        let mut end: Option<f64> = None;
        for (i, record) in reader.records().enumerate() {
            let record = record.map_err(|e| read(&e))?;
            let line = record.position().map_or(i as u64 + 2, |p| p.line());
            if end.is_some() {
                return Err(ReplayError::Value {
                    path: path.to_owned(),
                    line,
                    column: "phase".into(),
                    value: phase_col
                        .and_then(|c| record.get(c))
                        .map_or_else(String::new, crate::body_wall::record::shown),
                    requirement: "nothing after the row of phase `end` (the end of the run)",
                });
            }
            let number = |c: usize| parse_number(path, &header, &record, line, c);
            let t = number(t_col)?;
            if times.last().is_some_and(|&last| !(t > last)) {
                return Err(ReplayError::Value {
                    path: path.to_owned(),
                    line,
                    column: "t".into(),
                    value: t.to_string(),
                    requirement: "after the previous row's time",
                });
            }
            if phase_col.and_then(|c| record.get(c)) == Some(END_PHASE) {
                end = Some(t);
                continue;
            }
            times.push(t);
            values.push(Vector3::new(
                number(xyz[0])?,
                number(xyz[1])?,
                number(xyz[2])?,
            ));
            phases.push(phase_of(phase_col.and_then(|c| record.get(c))));
        }
        if times.is_empty() {
            return Err(read(&"no rows"));
        }
        Ok(Self {
            times,
            values,
            phases,
            mode,
            next: 0,
            stopped: StopLatch::default(),
            end,
        })
    }

    /// Rows in the recording.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether the recording has no rows (never: [`ReplayHand::from_csv`] refuses that).
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
}

impl HandAgent for ReplayHand {
    fn act(&mut self, p: &Perception) -> HandAction {
        let last = self.times.len() - 1;
        if self.stopped.reason().is_some() || p.t > self.times[last] + TIME_EPS {
            return self.stopped.stop(StopReason::EndOfRecording);
        }
        while self.next < last && self.times[self.next + 1] <= p.t + TIME_EPS {
            self.next += 1;
        }
        let v = self.values[self.next];
        let force = match self.mode {
            Mode::Force => v,
            Mode::Target(imp) => imp.force(
                &Point3::from(v),
                &Vector3::zeros(),
                &p.handle_world,
                &p.handle_velocity_world,
            ),
        };
        HandAction {
            force_world: force,
            phase: self.phases[self.next],
            stop: None,
        }
    }

    fn target_world(&self) -> Option<Point3<f64>> {
        match self.mode {
            Mode::Target(_) => self.values.get(self.next).map(|v| Point3::from(*v)),
            Mode::Force => None,
        }
    }

    fn finished_before(&self, t: f64) -> bool {
        self.end.is_some_and(|end| t >= end - TIME_EPS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn file(text: &str) -> tempfile::NamedTempFile {
        let mut f = tempfile::NamedTempFile::new().expect("temp");
        f.write_all(text.as_bytes()).expect("write");
        f
    }

    fn at(t: f64) -> Perception {
        Perception {
            t,
            handle_world: Point3::new(0.0, 0.0, 0.3),
            handle_velocity_world: Vector3::zeros(),
            incision_world: Point3::origin(),
            haptic_force_world: Vector3::zeros(),
            tip_world: Point3::new(0.0, 0.0, -0.1),
        }
    }

    #[test]
    fn rows_are_held_until_the_next_and_the_end_lets_go() {
        let f = file("t,force_x,force_y,force_z,phase\n0,1,0,0,warmup\n0.002,2,0,0,slide\n");
        let mut h = ReplayHand::from_csv(f.path(), None).expect("valid");
        assert_eq!(h.act(&at(0.0)).force_world.x, 1.0);
        assert_eq!(h.act(&at(0.001)).force_world.x, 1.0);
        let a = h.act(&at(0.002));
        assert_eq!((a.force_world.x, a.phase), (2.0, HandPhase::Slide));
        assert_eq!(h.act(&at(0.003)).stop, Some(StopReason::EndOfRecording));
        // Reported once; afterwards the hand is idle.
        let after = h.act(&at(0.004));
        assert_eq!((after.stop, after.phase), (None, HandPhase::Done));
        assert_eq!(after.force_world, Vector3::zeros());
    }

    #[test]
    fn a_row_of_phase_end_ends_the_task_before_its_step_and_nothing_may_follow_it() {
        let f = file(
            "t,force_x,force_y,force_z,phase\n0,1,0,0,external\n0.001,2,0,0,external\n0.002,0,0,0,end\n",
        );
        let h = ReplayHand::from_csv(f.path(), None).expect("valid");
        assert_eq!(h.len(), 2, "the end row is not a row to replay");
        assert!(!h.finished_before(0.001));
        assert!(h.finished_before(0.002) && h.finished_before(0.0020000000001));
        // Without it, a recording never ends a run by itself.
        let f = file("t,force_x,force_y,force_z,phase\n0,1,0,0,external\n");
        assert!(
            !ReplayHand::from_csv(f.path(), None)
                .expect("valid")
                .finished_before(1e9)
        );
        let f = file(
            "t,force_x,force_y,force_z,phase\n0,1,0,0,external\n0.001,0,0,0,end\n0.002,1,0,0,external\n",
        );
        let e = ReplayHand::from_csv(f.path(), None)
            .expect_err("a row after the end")
            .to_string();
        assert!(
            e.contains(":4: phase = `external`") && e.contains("nothing after"),
            "{e}"
        );
    }

    #[test]
    fn a_target_recording_pulls_the_handle_with_the_impedance() {
        let f = file("t,target_x,target_y,target_z\n0,0.01,0,0.3\n");
        let imp = Impedance {
            stiffness: 500.0,
            damping: 10.0,
        };
        assert!(matches!(
            ReplayHand::from_csv(f.path(), None),
            Err(ReplayError::NoImpedance { .. })
        ));
        let mut h = ReplayHand::from_csv(f.path(), Some(imp)).expect("valid");
        assert!((h.act(&at(0.0)).force_world - Vector3::new(5.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn bad_files_name_the_line_column_and_value() {
        let f = file("t,force_x,force_y,force_z\n0,1,0,0\n0.001,nan,0,0\n");
        let e = ReplayHand::from_csv(f.path(), None)
            .expect_err("nan")
            .to_string();
        assert!(e.contains(":3: force_x = `nan`"), "{e}");
        let f = file("t,force_x,force_y,force_z\n0.1,1,0,0\n0.1,1,0,0\n");
        let e = ReplayHand::from_csv(f.path(), None)
            .expect_err("time")
            .to_string();
        assert!(
            e.contains(":3: t = `0.1`") && e.contains("after the previous"),
            "{e}"
        );
        let f = file("time,fx\n0,1\n");
        let e = ReplayHand::from_csv(f.path(), None)
            .expect_err("header")
            .to_string();
        assert!(e.contains("found: time,fx"), "{e}");
        // A column twice, or both a force and a target: which one to replay is ambiguous.
        let f = file("t,force_x,force_x,force_y,force_z\n0,1,2,0,0\n");
        let e = ReplayHand::from_csv(f.path(), None)
            .expect_err("twice")
            .to_string();
        assert!(e.contains("column `force_x` appears more than once"), "{e}");
        let f = file("t,force_x,force_y,force_z,target_x,target_y,target_z\n0,1,0,0,0,0,0.3\n");
        let e = ReplayHand::from_csv(f.path(), None)
            .expect_err("both")
            .to_string();
        assert!(e.contains("both force_x"), "{e}");
        // A long bad field is shown cut, not echoed whole.
        let long = "x".repeat(5000);
        let f = file(&format!("t,force_x,force_y,force_z\n0,{long},0,0\n"));
        let e = ReplayHand::from_csv(f.path(), None)
            .expect_err("long")
            .to_string();
        assert!(e.len() < 300 && e.contains("(5000 bytes)"), "{}", e.len());
    }
}
