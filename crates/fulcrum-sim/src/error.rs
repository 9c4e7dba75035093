//! The errors of a scene and the checks that make them: it imports only the range types (a
//! leaf), so that every stage's section (`sensors`, `controller`, `haptics`, `agent`,
//! `body_wall`, …) checks its own values with the same words, and the scene file composes them.

pub use crate::range::number_text;
use std::path::{Path, PathBuf};

/// A scene that cannot be used: names the file, the field and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// Reading the file failed.
    #[error("{path}: {message}")]
    Read {
        /// The scene file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// TOML syntax, an unknown key or a value of the wrong type (the message names the key and
    /// the line).
    #[error("{path}: {message}")]
    Parse {
        /// The scene file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A value out of range.
    #[error("{path}: {field} = {value} is invalid: it must be {requirement}")]
    Invalid {
        /// The scene file.
        path: PathBuf,
        /// Dotted path of the field.
        field: String,
        /// The value.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
    /// A table wall's curve that cannot be used: where (the field, or the table file and line)
    /// and why.
    #[error("{path}: {at}: {message}")]
    Table {
        /// The scene file.
        path: PathBuf,
        /// `body_wall.lateral.points[k]`, `body_wall.lateral.file`, or the table's `file:line`.
        at: String,
        /// What is wrong.
        message: String,
    },
    /// A `[[fixtures]]` table whose shape or mesh cannot be used: which one and why.
    #[error("{path}: {at}: {message}")]
    Fixture {
        /// The scene file.
        path: PathBuf,
        /// `fixtures[k] ("name")`, or the mesh file.
        at: String,
        /// What is wrong.
        message: String,
    },
    /// An `[[expect]]` table that cannot be checked.
    #[error("{path}: expect[{index}].{field} = {value} is invalid: it must be {requirement}")]
    Expectation {
        /// The scene file.
        path: PathBuf,
        /// Which table (0-based, in file order).
        index: usize,
        /// The field within it.
        field: &'static str,
        /// The value.
        value: String,
        /// What it must be.
        requirement: String,
    },
    /// A value set by path (`fulcrum sweep --set`, Python's `Scene.set`) does not fit the scene.
    #[error("{path}: {error}")]
    Override {
        /// The scene file.
        path: PathBuf,
        /// The path, the value and what it must be.
        error: OverrideError,
    },
}

/// Why a value could not be set (before the scene's own validation).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field} = {value} is invalid: it must be {requirement}")]
pub struct OverrideError {
    /// The path as given, or the prefix of it that does not exist.
    pub field: String,
    /// The value, as text.
    pub value: String,
    /// What it must be.
    pub requirement: String,
    /// The value is of another type than the scene's there (a `TypeError` in Python), not out
    /// of range or at no path.
    pub wrong_type: bool,
}

/// The checks of one scene file's values: each failure a [`SceneError::Invalid`] naming the file,
/// the dotted field and the value.
#[derive(Debug, Clone, Copy)]
pub struct Fields<'a> {
    /// The scene file.
    pub path: &'a Path,
}

impl<'a> Fields<'a> {
    /// Checks of the scene at `path`.
    pub fn new(path: &'a Path) -> Self {
        Self { path }
    }

    /// `field = value` is invalid: it must be `requirement`.
    pub fn invalid(&self, field: &str, value: String, requirement: &'static str) -> SceneError {
        SceneError::Invalid {
            path: self.path.to_owned(),
            field: field.into(),
            value,
            requirement,
        }
    }

    /// [`Fields::invalid`] for a number, shown as [`number_text`] shows it.
    pub fn bad(&self, field: &str, value: f64, requirement: &'static str) -> SceneError {
        self.invalid(field, number_text(value), requirement)
    }

    /// Finite and in `[lo, hi]`.
    pub fn within(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        requirement: &'static str,
    ) -> Result<(), SceneError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.bad(field, v, requirement))
        }
    }
}
