//! A force–deflection record, the input of `fulcrum fit-wall` (what `fulcrum probe-wall` writes, or
//! a bench measurement): CSV columns `t` (s), `deflection` (m), `force` (N), optionally `velocity`
//! (m/s). Read here, beside the models it is fitted to, so that the reader is one function with
//! its own error (the fuzz target `record` drives it without the experiments' dependencies).
//!
//! Everything a record can do wrong is refused with the file, the line and the column: a missing
//! or repeated column, a field that is not a finite number, times that do not increase, too few
//! rows or too many (counted in rows and in bytes read, so a device that never ends is refused),
//! no motion, no force, and the opposite sign convention (it would fit a negative stiffness).

use crate::range::{MAX_MAGNITUDE, number_text};
use std::path::Path;

/// One sample of a record: time, deflection, its rate, force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// s.
    pub t: f64,
    /// m.
    pub deflection: f64,
    /// m/s.
    pub velocity: f64,
    /// N (positive: pushing back against the deflection).
    pub force: f64,
}

/// The fewest samples a record may have.
pub const MIN_SAMPLES: usize = 10;
/// The most samples read (1000 s at 1 kHz).
pub const MAX_SAMPLES: usize = 1_000_000;
/// The most bytes a record may have (1 million rows of four long numbers fit in 100 MB): the cap
/// counts bytes read, so a device that never ends (`/dev/zero`) is refused, not read forever.
pub const MAX_RECORD_BYTES: u64 = 256 << 20;

/// A record that cannot be used: where (`file`, or `file:line`) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{at}: {message}")]
pub struct RecordError {
    /// `file` or `file:line`.
    pub at: String,
    /// What is wrong.
    pub message: String,
}

impl RecordError {
    fn new(at: impl std::fmt::Display, message: impl Into<String>) -> Self {
        Self {
            at: at.to_string(),
            message: message.into(),
        }
    }
}

/// Every `k`-th sample (the first kept), with `k` the smallest stride that leaves at most `max`
/// (at least [`MIN_SAMPLES`]); returns the samples and `k` (1: the record as it is).
pub fn decimate(samples: &[Sample], max: usize) -> (Vec<Sample>, usize) {
    let max = max.max(MIN_SAMPLES);
    if samples.len() <= max {
        return (samples.to_vec(), 1);
    }
    let stride = samples.len().div_ceil(max);
    (samples.iter().step_by(stride).copied().collect(), stride)
}

/// Reads a record file (see the module's doc); an error names the file and line.
pub fn read_record(path: &Path) -> Result<Vec<Sample>, RecordError> {
    // Read whole within the record's cap first: a pipe nobody writes to is refused after a
    // wait, not read for ever.
    let bytes = crate::input::read_bytes(path, MAX_RECORD_BYTES)
        .map_err(|m| RecordError::new(path.display(), m))?;
    read_record_from(&bytes[..], path)
}

/// [`read_record`] from any reader; `path` names it in errors.
pub fn read_record_from(
    input: impl std::io::Read,
    path: &Path,
) -> Result<Vec<Sample>, RecordError> {
    read_capped(input, path, MAX_RECORD_BYTES)
}

/// The position of column `name` in `header`, if it is there once; twice (which one would be
/// read?) is an error naming it and showing the header. Every CSV input with named columns
/// finds them through this (records, table walls, replayed hands).
pub(crate) fn column_once(header: &[&str], name: &str) -> Result<Option<usize>, String> {
    let mut at = header.iter().enumerate().filter(|(_, h)| **h == name);
    match (at.next(), at.next()) {
        (Some((k, _)), None) => Ok(Some(k)),
        (None, _) => Ok(None),
        (Some(_), Some(_)) => Err(format!(
            "column `{name}` appears more than once (the header has: {}): which one is meant is ambiguous",
            header.join(",")
        )),
    }
}

/// The positions of the `required` and `optional` columns in `header` ([`column_once`]); a
/// missing required column is an error that names it and shows the header.
pub(crate) fn columns<const R: usize, const O: usize>(
    header: &[&str],
    required: [&str; R],
    optional: [&str; O],
) -> Result<([usize; R], [Option<usize>; O]), String> {
    let mut found = [0; R];
    for (slot, name) in found.iter_mut().zip(required) {
        *slot = column_once(header, name)?.ok_or_else(|| {
            format!(
                "missing column `{name}` (the header has: {}); columns: {}",
                header.join(","),
                required.join(", ")
            )
        })?;
    }
    let mut extra = [None; O];
    for (slot, name) in extra.iter_mut().zip(optional) {
        *slot = column_once(header, name)?;
    }
    Ok((found, extra))
}

/// At most 40 characters of a field for a message (a 5 MiB field is not echoed whole).
pub(crate) fn shown(text: &str) -> String {
    match text.char_indices().nth(40) {
        Some((end, _)) => format!("{}… ({} bytes)", &text[..end], text.len()),
        None => text.to_owned(),
    }
}

/// A reader that fails once more than `cap` bytes came (not merely as many).
struct Capped<R> {
    inner: R,
    left: u64,
    cap: u64,
}

impl<R: std::io::Read> std::io::Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.left == 0 {
            // At the cap: the end of the input, or too much of it.
            let mut one = [0u8; 1];
            return match self.inner.read(&mut one)? {
                0 => Ok(0),
                _ => Err(std::io::Error::other(format!(
                    "more than {} bytes: a record of at most 1 million rows (is this a device or \
                     a stream that never ends?)",
                    self.cap
                ))),
            };
        }
        let n = buf
            .len()
            .min(usize::try_from(self.left).unwrap_or(usize::MAX));
        let got = self.inner.read(&mut buf[..n])?;
        self.left -= got as u64;
        Ok(got)
    }
}

fn read_capped(
    input: impl std::io::Read,
    path: &Path,
    cap: u64,
) -> Result<Vec<Sample>, RecordError> {
    let name = path.display();
    let at = |line: u64| format!("{name}:{line}");
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(Capped {
            inner: input,
            left: cap,
            cap,
        });
    let header = reader
        .headers()
        .map_err(|e| RecordError::new(&name, e.to_string()))?
        .clone();
    let header: Vec<&str> = header.iter().collect();
    let ([ct, cd, cf], [cv]) = columns(&header, ["t", "deflection", "force"], ["velocity"])
        .map_err(|m| RecordError::new(at(1), m))?;
    let mut rows: Vec<(f64, f64, Option<f64>, f64)> = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            RecordError::new(
                if line > 0 { at(line) } else { name.to_string() },
                e.to_string(),
            )
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let num = |c: usize, column: &str| -> Result<f64, RecordError> {
            let text = record.get(c).unwrap_or("");
            match text.parse::<f64>() {
                Ok(v) if v.abs() <= MAX_MAGNITUDE => Ok(v),
                Ok(v) if v.is_finite() => Err(RecordError::new(
                    at(line),
                    format!(
                        "column `{column}` = {} is invalid: it must be at most {} in magnitude (SI units: s, m, m/s, N)",
                        number_text(v),
                        number_text(MAX_MAGNITUDE)
                    ),
                )),
                _ => Err(RecordError::new(
                    at(line),
                    format!(
                        "column `{column}` = {:?} is not a finite number",
                        shown(text)
                    ),
                )),
            }
        };
        let t = num(ct, "t")?;
        if let Some(&(prev, ..)) = rows.last()
            && !(t > prev)
        {
            return Err(RecordError::new(
                at(line),
                format!(
                    "t = {} after {} is invalid: it must be increasing times",
                    number_text(t),
                    number_text(prev)
                ),
            ));
        }
        let v = cv.map(|c| num(c, "velocity")).transpose()?;
        rows.push((t, num(cd, "deflection")?, v, num(cf, "force")?));
        if rows.len() > MAX_SAMPLES {
            return Err(RecordError::new(
                at(line),
                format!("more than {MAX_SAMPLES} rows: a record of at most 1 million rows"),
            ));
        }
    }
    let samples = with_velocity(&rows);
    check_record(path, &samples)?;
    Ok(samples)
}

/// Samples with their velocity: as given, or by central differences (one-sided at the ends).
fn with_velocity(rows: &[(f64, f64, Option<f64>, f64)]) -> Vec<Sample> {
    let n = rows.len();
    (0..n)
        .map(|k| {
            let (t, d, v, f) = rows[k];
            let derived = || {
                let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
                if a == b {
                    0.0
                } else {
                    (rows[b].1 - rows[a].1) / (rows[b].0 - rows[a].0)
                }
            };
            Sample {
                t,
                deflection: d,
                velocity: v.unwrap_or_else(derived),
                force: f,
            }
        })
        .collect()
}

fn check_record(path: &Path, s: &[Sample]) -> Result<(), RecordError> {
    let name = path.display();
    if s.len() < MIN_SAMPLES {
        return Err(RecordError::new(
            &name,
            format!(
                "{} rows is invalid: it must be at least 10 rows of t, deflection, force",
                s.len()
            ),
        ));
    }
    let (lo, hi) = s.iter().fold((f64::MAX, f64::MIN), |(lo, hi), x| {
        (lo.min(x.deflection), hi.max(x.deflection))
    });
    if !(hi - lo > 1e-9) {
        return Err(RecordError::new(
            &name,
            format!(
                "deflection from {} to {} m is invalid: it must be a record with motion (the deflection must vary)",
                number_text(lo),
                number_text(hi)
            ),
        ));
    }
    if s.iter().all(|x| x.force == 0.0) {
        return Err(RecordError::new(
            &name,
            "force 0 throughout is invalid: it must be a record with force",
        ));
    }
    // A velocity derived from two close times can overflow (a deflection step over 1e-300 s).
    if let Some(bad) = s.iter().find(|x| !x.velocity.is_finite()) {
        return Err(RecordError::new(
            &name,
            format!(
                "the velocity at t = {} s is not finite (a deflection step over a vanishing time): times too close together for the deflection's change",
                number_text(bad.t)
            ),
        ));
    }
    // The convention: the force pushes back against the deflection (positive with it). A record
    // whose force goes along the deflection on the whole would fit a negative stiffness.
    // Refused only when it clearly does: a pure damper's Σ f·x is about 0 either way.
    let work: f64 = s.iter().map(|x| x.force * x.deflection).sum();
    let magnitude: f64 = s.iter().map(|x| (x.force * x.deflection).abs()).sum();
    if !work.is_finite() {
        return Err(RecordError::new(
            &name,
            format!(
                "Σ force × deflection = {} is invalid: it must be finite (forces and deflections of a physical record)",
                number_text(work)
            ),
        ));
    }
    if work < -0.5 * magnitude {
        return Err(RecordError::new(
            &name,
            format!(
                "Σ force × deflection = {} N·m is invalid: it must not be mostly negative: the force column is the wall's force pushing back against the deflection (positive with a positive deflection); this record has the opposite sign convention — negate its force column",
                number_text(work)
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(rows: usize) -> String {
        let body: String = (0..rows)
            .map(|k| {
                format!(
                    "{},{},{}\n",
                    k as f64 * 1e-3,
                    k as f64 * 1e-4,
                    k as f64 * 0.2
                )
            })
            .collect();
        format!("t,deflection,force\n{body}")
    }

    #[test]
    fn a_record_that_never_ends_is_refused_by_the_bytes_read() {
        // `/dev/zero` reports a size of 0; what counts is what is read.
        let e =
            read_capped(std::io::repeat(0), Path::new("/dev/zero"), 1 << 16).expect_err("refused");
        let message = e.to_string();
        assert!(
            message.contains("/dev/zero") && message.contains("more than 65536 bytes"),
            "{message}"
        );
        // A record of exactly the cap is read whole.
        let text = text(20);
        let n = text.len() as u64;
        let samples = read_capped(text.as_bytes(), Path::new("r.csv"), n).expect("reads");
        assert_eq!(samples.len(), 20);
        assert!(read_capped(text.as_bytes(), Path::new("r.csv"), n - 1).is_err());
    }

    #[test]
    fn a_record_velocity_is_derived_by_central_differences_when_absent() {
        let samples = read_record_from(text(20).as_bytes(), Path::new("r.csv")).expect("reads");
        // d = 0.1 t: the rate is 0.1 m/s everywhere (one-sided at the ends), to rounding.
        for s in &samples {
            assert!((s.velocity - 0.1).abs() < 1e-9, "{s:?}");
        }
        // Given, it is taken as it is.
        let given = "t,deflection,velocity,force\n".to_owned()
            + &(0..10)
                .map(|k| format!("{},{},7,{}\n", k as f64, k as f64 * 1e-3, k as f64))
                .collect::<String>();
        let samples = read_record_from(given.as_bytes(), Path::new("r.csv")).expect("reads");
        assert!(samples.iter().all(|s| s.velocity == 7.0));
    }

    #[test]
    fn an_ambiguous_or_incomplete_header_is_refused_naming_the_column_and_line() {
        let cases = [
            (
                "t,deflection,force,force\n",
                "column `force` appears more than once",
            ),
            (
                "t,deflection,velocity,force,velocity\n",
                "column `velocity` appears more than once",
            ),
            ("t,deflection\n", "missing column `force`"),
            ("time,deflection,force\n", "missing column `t`"),
        ];
        for (header, expected) in cases {
            let input = format!("{header}0,0,0,0,0\n");
            let e = read_record_from(input.as_bytes(), Path::new("r.csv")).expect_err(header);
            assert_eq!(e.at, "r.csv:1", "{e}");
            assert!(e.message.contains(expected), "{header}: {e}");
        }
    }

    #[test]
    fn a_bad_row_is_named_with_its_line_and_column() {
        let mut input = text(12);
        input.push_str("1,0.002,nan\n");
        let e = read_record_from(input.as_bytes(), Path::new("r.csv")).expect_err("nan");
        assert_eq!(e.at, "r.csv:14");
        assert!(
            e.message
                .contains("column `force` = \"nan\" is not a finite number"),
            "{e}"
        );
        // Beyond any physical magnitude: named with the line and the value, short.
        let mut input = text(12);
        input.push_str("1,0.002,1e300\n");
        let e = read_record_from(input.as_bytes(), Path::new("r.csv")).expect_err("huge");
        assert_eq!(e.at, "r.csv:14");
        assert!(
            e.message.contains("column `force` = 1e300 is invalid"),
            "{e}"
        );
        // A 5 MiB field is shown cut.
        let mut input = text(12);
        input.push_str(&format!("1,0.002,{}x\n", "7".repeat(5 << 20)));
        let e = read_record_from(input.as_bytes(), Path::new("r.csv")).expect_err("long");
        assert!(e.message.len() < 200, "{} bytes", e.message.len());
        let mut input = text(12);
        input.push_str("0.001,0.002,1\n");
        let e = read_record_from(input.as_bytes(), Path::new("r.csv")).expect_err("t");
        assert_eq!(e.at, "r.csv:14");
        assert!(e.message.contains("t = 0.001 after 0.011"), "{e}");
        let e = read_record_from(text(9).as_bytes(), Path::new("r.csv")).expect_err("short");
        assert!(e.message.starts_with("9 rows is invalid"), "{e}");
    }

    #[test]
    fn times_too_close_for_the_deflection_change_are_refused_not_given_an_infinite_rate() {
        let mut input = String::from("t,deflection,force\n");
        for k in 0..10 {
            input.push_str(&format!(
                "{:e},{},{}\n",
                k as f64 * 1e-320,
                k as f64,
                k as f64
            ));
        }
        let e = read_record_from(input.as_bytes(), Path::new("r.csv")).expect_err("refused");
        assert!(e.message.contains("velocity"), "{e}");
    }

    #[test]
    fn a_pure_damper_is_not_taken_for_the_opposite_sign_convention() {
        // f = c v on a sine: Σ f·x is about 0 (either sign by rounding), not negative.
        let mut input = String::from("t,deflection,force\n");
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let w = std::f64::consts::TAU;
            let (x, v) = (0.003 * (w * t).sin(), 0.003 * w * (w * t).cos());
            input.push_str(&format!("{t},{x:e},{:e}\n", 50.0 * v));
        }
        read_record_from(input.as_bytes(), Path::new("r.csv")).expect("a damper's record");
        // The same record with its force negated as well as a spring: refused.
        let mut input = String::from("t,deflection,force\n");
        for k in 0..100 {
            let x = 0.003 * (k as f64 * 0.1).sin();
            input.push_str(&format!("{},{x:e},{:e}\n", k as f64 * 1e-3, -2000.0 * x));
        }
        let e = read_record_from(input.as_bytes(), Path::new("r.csv")).expect_err("refused");
        assert!(e.message.contains("opposite sign convention"), "{e}");
    }

    #[test]
    fn decimation_keeps_the_first_sample_and_at_most_the_maximum() {
        let record: Vec<Sample> = (0..1_000_001)
            .map(|k| Sample {
                t: k as f64 * 1e-3,
                deflection: 0.0,
                velocity: 0.0,
                force: 0.0,
            })
            .collect();
        let (kept, stride) = decimate(&record, 20_000);
        assert_eq!(stride, 51);
        assert!(
            kept.len() <= 20_000 && kept.len() > 19_000,
            "{}",
            kept.len()
        );
        assert_eq!(kept[0], record[0]);
        assert_eq!(kept[1], record[51]);
        let (same, stride) = decimate(&record[..100], 20_000);
        assert_eq!((same.len(), stride), (100, 1));
    }
}
