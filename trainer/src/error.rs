//! Why a trainer configuration was refused: the file, then the field.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("reading config {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("config {path}")]
    File {
        path: PathBuf,
        #[source]
        source: Box<ConfigError>,
    },
    #[error(transparent)]
    Toml(#[from] toml::de::Error),
    #[error(transparent)]
    Sim(#[from] vehicle_sim::SimConfigError),
    #[error(transparent)]
    Policy(#[from] policy::PolicyError),
    #[error("{0}")]
    Invalid(String),
}

impl ConfigError {
    /// `Ok` when a count field is at least 1.
    pub fn at_least_one(field: &str, value: u64) -> Result<(), Self> {
        if value == 0 {
            return Err(ConfigError::Invalid(format!(
                "field `{field}` must be >= 1"
            )));
        }
        Ok(())
    }

    /// `Ok` when a float field is finite and above 0.
    pub fn positive(field: &str, value: f64) -> Result<(), Self> {
        if !(value.is_finite() && value > 0.0) {
            return Err(ConfigError::Invalid(format!(
                "field `{field}` = {value}: must be > 0"
            )));
        }
        Ok(())
    }
}
