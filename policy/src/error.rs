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

impl PolicyError {
    /// The first of `fields` (name, value) that is not finite and >= 0, as an error.
    pub fn check_non_negative(fields: &[(&'static str, f64)]) -> Result<(), PolicyError> {
        match fields
            .iter()
            .find(|(_, value)| !(value.is_finite() && *value >= 0.0))
        {
            Some(&(field, value)) => Err(PolicyError::InvalidParameter {
                field,
                value,
                reason: "must be finite and >= 0",
            }),
            None => Ok(()),
        }
    }
}
