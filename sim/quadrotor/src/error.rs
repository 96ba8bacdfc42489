//! Errors in a vehicle's parameters: each names the field and says how to fix it.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ParamError {
    #[error("vehicle field `{field}` = {value}: {fix}")]
    Invalid {
        field: String,
        value: String,
        fix: String,
    },
}

impl ParamError {
    pub fn new(field: &str, value: impl std::fmt::Display, fix: &str) -> Self {
        Self::Invalid {
            field: field.to_string(),
            value: value.to_string(),
            fix: fix.to_string(),
        }
    }

    /// The field this error names.
    pub fn field(&self) -> &str {
        match self {
            Self::Invalid { field, .. } => field,
        }
    }
}
