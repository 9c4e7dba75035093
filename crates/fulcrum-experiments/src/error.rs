//! Errors of the experiment runners; each names the file or parameter involved.

use std::path::PathBuf;

/// Anything that stops an experiment, with the file or field it concerns.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// Reading or writing a file failed.
    #[error("{path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Writing or parsing CSV failed.
    #[error("{path}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The CSV error.
        #[source]
        source: csv::Error,
    },
    /// An input CSV lacks a required column.
    #[error("{path}: missing column `{column}` (the header has: {header})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column that is missing.
        column: String,
        /// The header as read.
        header: String,
    },
    /// A field of an input CSV is not a number.
    #[error("{path}:{line}: column `{column}` = {value:?} is not a number")]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: u64,
        /// The column.
        column: String,
        /// The offending text.
        value: String,
    },
    /// A TOML file could not be parsed.
    #[error("{path}: {message}")]
    Toml {
        /// The file.
        path: PathBuf,
        /// The parser's message (it names the key and the line).
        message: String,
    },
    /// A parameter is out of range.
    #[error("{field} = {value} is invalid: it must be {requirement}")]
    Param {
        /// The parameter (as spelled on the command line or in the file).
        field: String,
        /// The value given.
        value: String,
        /// What it must be.
        requirement: String,
    },
    /// The estimator configuration is invalid.
    #[error(transparent)]
    Estimators(#[from] fulcrum_sim::EstimatorConfigError),
    /// A motion description is invalid.
    #[error(transparent)]
    Motion(#[from] fulcrum_sim::MotionError),
    /// A scene or its robot is invalid.
    #[error(transparent)]
    Scene(#[from] fulcrum_sim::world::WorldError),
    /// Recording to rerun failed.
    #[error(transparent)]
    Record(#[from] fulcrum_record::RecordError),
    /// Drawing a plot failed.
    #[error("{path}: plotting failed: {message}")]
    Plot {
        /// The image file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl ExperimentError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| Self::Io { path, source }
    }

    pub(crate) fn csv(path: impl Into<PathBuf>) -> impl FnOnce(csv::Error) -> Self {
        let path = path.into();
        move |source| Self::Csv { path, source }
    }

    pub(crate) fn param(field: &str, value: impl ToString, requirement: &str) -> Self {
        Self::Param {
            field: field.into(),
            value: value.to_string(),
            requirement: requirement.into(),
        }
    }
}
