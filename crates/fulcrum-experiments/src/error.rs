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
    /// A measurement log could not be read (the message names the line and column).
    #[error("{path}: {error}")]
    Log {
        /// The file.
        path: PathBuf,
        /// What is wrong, where.
        error: fulcrum_estimation::LogError,
    },
    /// An input file could not be read whole within its cap (a folder, a device that never
    /// ends, a pipe nobody writes to: `fulcrum_sim::input`).
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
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
    /// The simulation diverged: the run stopped there, every step before it is in the outputs.
    #[error(
        "{scene}: the simulation diverged at step {step} (t = {t} s): {quantity} went non-finite or out of bounds; every step before it was kept. Likely cause: a stiffness, damping or gain too high for dt = {dt} s (try more physics_substeps or a smaller dt), or an absurd input (a force, a position)"
    )]
    Diverged {
        /// The scene.
        scene: String,
        /// The step that diverged.
        step: u64,
        /// Its time, s.
        t: f64,
        /// What diverged.
        quantity: &'static str,
        /// The scene's control period, s.
        dt: f64,
    },
    /// Recording to rerun failed.
    #[error(transparent)]
    Record(#[from] fulcrum_record::RecordError),
    /// An output path that is refused (an input of the command, a folder, a block device, …).
    #[error("{path}: {message}")]
    Output {
        /// The output path as given.
        path: PathBuf,
        /// Why it is refused.
        message: String,
    },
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
    /// The text of an input file (a scene, a sweep's values, a baseline, a params file), read
    /// within `fulcrum_sim::input::TEXT_CAP`.
    pub(crate) fn read_text(path: &std::path::Path) -> Result<String, Self> {
        fulcrum_sim::input::read_text(path, fulcrum_sim::input::TEXT_CAP).map_err(|message| {
            Self::Input {
                path: path.to_owned(),
                message,
            }
        })
    }

    /// The bytes of an input table (a CSV), read within `fulcrum_sim::input::TABLE_CAP`.
    pub(crate) fn read_table(path: &std::path::Path) -> Result<Vec<u8>, Self> {
        fulcrum_sim::input::read_bytes(path, fulcrum_sim::input::TABLE_CAP).map_err(|message| {
            Self::Input {
                path: path.to_owned(),
                message,
            }
        })
    }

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

/// `Err(Diverged)` when the run of `scene` (control period `dt`) ended by diverging.
pub fn check_diverged(
    scene: &str,
    outcome: &fulcrum_sim::run::RunOutcome,
    dt: f64,
) -> Result<(), ExperimentError> {
    match outcome.stop {
        fulcrum_sim::run::StopCause::Diverged { step, t, quantity } => {
            Err(ExperimentError::Diverged {
                scene: scene.to_owned(),
                step,
                t,
                quantity,
                dt,
            })
        }
        _ => Ok(()),
    }
}
