//! Errors of the policy library.

/// Why a policy or its parameters were refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PolicyError {
    #[error("field `{field}` = {value}: {reason}")]
    InvalidParameter {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("field `{field}`: {reason}")]
    Shape { field: &'static str, reason: String },
}
