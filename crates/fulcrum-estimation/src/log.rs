//! Reading a measurement log: a CSV with columns `t, p_x, p_y, p_z, i_x, i_y, i_z` (world frame,
//! SI), one [`Sample`] per row. Other columns are ignored; an empty field is a missing value
//! (NaN, which the estimators skip and count). A field that is not a number is an error naming
//! its line and column: it is a broken file, not a missing sample.

use crate::Sample;
use nalgebra::Vector3;
use std::io::Read;

/// The measurement columns, in order: time, wrist position, instrument direction.
pub const MEASUREMENT_COLUMNS: [&str; 7] = ["t", "p_x", "p_y", "p_z", "i_x", "i_y", "i_z"];

/// Why a log could not be read. Line numbers are 1-based, the header is line 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The CSV itself is malformed (unequal row lengths, invalid UTF-8, an I/O error).
    #[error("{message}")]
    Csv {
        /// The line, when the CSV reader knows it.
        line: Option<u64>,
        /// What the CSV reader said.
        message: String,
    },
    /// A measurement column is not in the header.
    #[error("no column `{column}` (header: {header})")]
    MissingColumn {
        /// The missing column.
        column: String,
        /// The header as read.
        header: String,
    },
    /// A field is neither empty nor a number.
    #[error("line {line}: column `{column}` = {value:?} is not a number")]
    NotANumber {
        /// The line.
        line: u64,
        /// The column.
        column: String,
        /// The field as written.
        value: String,
    },
}

impl From<csv::Error> for LogError {
    fn from(e: csv::Error) -> Self {
        Self::Csv {
            line: e.position().map(|p| p.line()),
            message: e.to_string(),
        }
    }
}

/// A [`Sample`] and the line it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogRow {
    /// 1-based line number in the file.
    pub line: u64,
    /// The sample as written (not validated: it may be missing, non-finite, out of order).
    pub sample: Sample,
}

/// Reads a measurement log row by row, in constant memory.
pub struct MeasurementLog<R: Read> {
    reader: csv::Reader<R>,
    columns: [usize; 7],
    record: csv::StringRecord,
}

impl MeasurementLog<std::fs::File> {
    /// Opens a log file.
    pub fn open(path: &std::path::Path) -> Result<Self, LogError> {
        let file = std::fs::File::open(path).map_err(|e| LogError::Csv {
            line: None,
            message: e.to_string(),
        })?;
        Self::from_reader(file)
    }
}

impl<R: Read> MeasurementLog<R> {
    /// Reads the header from `reader` and finds the measurement columns.
    pub fn from_reader(reader: R) -> Result<Self, LogError> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(reader);
        let header = reader.headers()?.clone();
        let mut columns = [0usize; 7];
        for (slot, name) in columns.iter_mut().zip(MEASUREMENT_COLUMNS) {
            *slot =
                header
                    .iter()
                    .position(|h| h == name)
                    .ok_or_else(|| LogError::MissingColumn {
                        column: name.into(),
                        header: header.iter().collect::<Vec<_>>().join(","),
                    })?;
        }
        Ok(Self {
            reader,
            columns,
            record: csv::StringRecord::new(),
        })
    }

    /// The next row, `None` at the end of the file.
    pub fn next_row(&mut self) -> Option<Result<LogRow, LogError>> {
        match self.reader.read_record(&mut self.record) {
            Ok(true) => {}
            Ok(false) => return None,
            Err(e) => return Some(Err(e.into())),
        }
        let line = self.record.position().map_or(0, |p| p.line());
        let mut v = [0.0; 7];
        for (k, (&col, name)) in self.columns.iter().zip(MEASUREMENT_COLUMNS).enumerate() {
            let text = self.record.get(col).unwrap_or("");
            v[k] = if text.is_empty() {
                f64::NAN
            } else {
                match text.parse::<f64>() {
                    Ok(x) => x,
                    Err(_) => {
                        return Some(Err(LogError::NotANumber {
                            line,
                            column: name.into(),
                            value: text.chars().take(64).collect(),
                        }));
                    }
                }
            };
        }
        Some(Ok(LogRow {
            line,
            sample: Sample {
                t: v[0],
                p_world: Vector3::new(v[1], v[2], v[3]),
                dir_world: Vector3::new(v[4], v[5], v[6]),
            },
        }))
    }
}

impl<R: Read> Iterator for MeasurementLog<R> {
    type Item = Result<LogRow, LogError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_row()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_rows_with_missing_fields_and_names_a_bad_one() {
        let text = "i_z,t,p_x,p_y,p_z,i_x,i_y,extra\n-1,0,0.1,0.2,0.3,0,0,x\n,0.001,0.1,0.2,0.3,0,0,y\n-1,0.002,0.1,abc,0.3,0,0,z\n";
        let mut log = MeasurementLog::from_reader(text.as_bytes()).expect("header");
        let first = log.next_row().expect("row").expect("ok");
        assert_eq!(first.line, 2);
        assert_eq!(first.sample.dir_world, Vector3::new(0.0, 0.0, -1.0));
        let second = log.next_row().expect("row").expect("ok");
        assert!(second.sample.dir_world.z.is_nan());
        let e = log.next_row().expect("row").expect_err("abc");
        assert_eq!(
            e,
            LogError::NotANumber {
                line: 4,
                column: "p_y".into(),
                value: "abc".into()
            }
        );
        assert!(log.next_row().is_none());
    }

    #[test]
    fn a_missing_column_is_named_with_the_header() {
        let e = MeasurementLog::from_reader("t,p_x\n".as_bytes())
            .err()
            .expect("error");
        assert!(
            e.to_string().contains("`p_y`") && e.to_string().contains("t,p_x"),
            "{e}"
        );
    }
}
