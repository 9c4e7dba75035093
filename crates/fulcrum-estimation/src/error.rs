//! Parameter validation errors.

/// A parameter outside its valid range. `field` is the parameter's name as in the params struct.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// A real-valued parameter is out of range (or not finite).
    #[error("{field} = {value} is invalid: it must be {requirement}")]
    OutOfRange {
        /// Name of the parameter.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What the value must be.
        requirement: &'static str,
    },
    /// A count is out of range.
    #[error("{field} = {value} is invalid: it must be {requirement}")]
    CountOutOfRange {
        /// Name of the parameter.
        field: &'static str,
        /// The value given.
        value: usize,
        /// What the value must be.
        requirement: &'static str,
    },
}

impl ParamError {
    /// Name of the parameter.
    pub fn field(&self) -> &'static str {
        match self {
            Self::OutOfRange { field, .. } | Self::CountOutOfRange { field, .. } => field,
        }
    }

    /// The value given, as text.
    pub fn value_text(&self) -> String {
        match self {
            Self::OutOfRange { value, .. } => value.to_string(),
            Self::CountOutOfRange { value, .. } => value.to_string(),
        }
    }

    /// The value given, as a number.
    pub fn value(&self) -> f64 {
        match self {
            Self::OutOfRange { value, .. } => *value,
            Self::CountOutOfRange { value, .. } => *value as f64,
        }
    }

    /// What the value must be.
    pub fn requirement(&self) -> &'static str {
        match self {
            Self::OutOfRange { requirement, .. } | Self::CountOutOfRange { requirement, .. } => {
                requirement
            }
        }
    }
}

pub(crate) fn positive(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            field,
            value,
            requirement: "finite and > 0",
        })
    }
}

pub(crate) fn non_negative(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            field,
            value,
            requirement: "finite and ≥ 0",
        })
    }
}

pub(crate) fn in_open_unit_interval(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value > 0.0 && value < 1.0 {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            field,
            value,
            requirement: "in (0, 1)",
        })
    }
}

/// The largest buffer or window an estimator allocates, slots: a million axes is 1000 s of
/// motion at 1 kHz and tens of MB; 2^62 slots would abort the process allocating.
pub const MAX_BUFFER_LEN: usize = 1_000_000;

pub(crate) fn at_least(field: &'static str, value: usize, min: usize) -> Result<(), ParamError> {
    if (min..=MAX_BUFFER_LEN).contains(&value) {
        Ok(())
    } else {
        Err(ParamError::CountOutOfRange {
            field,
            value,
            requirement: if min == 2 {
                "in [2, 1000000]"
            } else {
                "in [1, 1000000]"
            },
        })
    }
}
