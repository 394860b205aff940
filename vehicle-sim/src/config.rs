//! The simulator's TOML configuration. Every field has the seed's value as its default, so an
//! empty file (or no file) is the seed simulator.
//!
//! ```toml
//! [model]
//! mass_kg = 1.0
//! gravity_mps2 = 1.0
//! linear_drag_per_s = 1.0
//! pitch_drag_per_s = 0.3
//! turning_constant_m = 1.0
//! max_thrust_n = 1.0
//! dt_secs = 0.01
//!
//! [world]
//! x_min_m = -0.75
//! x_max_m = 0.75
//! y_min_m = -0.5
//! y_max_m = 0.5
//! hit_radius_m = 0.1
//! ```

use serde::{Deserialize, Serialize};

use crate::model::ModelParams;
use crate::world::World;

/// The `[model]` and `[world]` tables. Other programs embed these tables in their own configs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub model: ModelParams,
    pub world: World,
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum SimConfigError {
    // Transparent: the parser's message is printed once in an error chain.
    #[error(transparent)]
    Toml(#[from] toml::de::Error),
    #[error("field `{field}` = {value}: {reason}")]
    Invalid {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
}

impl SimConfig {
    /// Parses and validates TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, SimConfigError> {
        let config: SimConfig = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Checks the values a flight cannot run with (the TOML parser checks types and names).
    pub fn validate(&self) -> Result<(), SimConfigError> {
        self.model.validate()?;
        self.world.validate()
    }
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    reason: &'static str,
) -> Result<(), SimConfigError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(SimConfigError::Invalid {
            field,
            value,
            reason,
        })
    }
}

impl ModelParams {
    pub fn validate(&self) -> Result<(), SimConfigError> {
        check(
            "model.mass_kg",
            self.mass_kg,
            self.mass_kg > 0.0,
            "must be > 0",
        )?;
        check(
            "model.dt_secs",
            self.dt_secs,
            self.dt_secs > 0.0,
            "must be > 0",
        )?;
        check(
            "model.max_thrust_n",
            self.max_thrust_n,
            self.max_thrust_n >= 0.0,
            "must be >= 0",
        )?;
        check(
            "model.gravity_mps2",
            self.gravity_mps2,
            true,
            "must be finite",
        )?;
        check(
            "model.linear_drag_per_s",
            self.linear_drag_per_s,
            true,
            "must be finite",
        )?;
        check(
            "model.pitch_drag_per_s",
            self.pitch_drag_per_s,
            true,
            "must be finite",
        )?;
        check(
            "model.turning_constant_m",
            self.turning_constant_m,
            true,
            "must be finite",
        )
    }
}

impl World {
    pub fn validate(&self) -> Result<(), SimConfigError> {
        check(
            "world.x_min_m",
            self.x_min_m,
            self.x_min_m < self.x_max_m,
            "must be < x_max_m",
        )?;
        check("world.x_max_m", self.x_max_m, true, "must be finite")?;
        check(
            "world.y_min_m",
            self.y_min_m,
            self.y_min_m < self.y_max_m,
            "must be < y_max_m",
        )?;
        check("world.y_max_m", self.y_max_m, true, "must be finite")?;
        check(
            "world.hit_radius_m",
            self.hit_radius_m,
            self.hit_radius_m > 0.0,
            "must be > 0",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_seed() {
        assert_eq!(SimConfig::from_toml_str("").unwrap(), SimConfig::default());
    }

    #[test]
    fn documented_example_parses_to_the_defaults() {
        let doc = include_str!("config.rs");
        let example: String = doc
            .lines()
            .skip_while(|l| !l.starts_with("//! ```toml"))
            .skip(1)
            .take_while(|l| !l.starts_with("//! ```"))
            .map(|l| format!("{}\n", l.trim_start_matches("//!").trim_start()))
            .collect();
        assert!(example.contains("dt_secs"));
        assert_eq!(
            SimConfig::from_toml_str(&example).unwrap(),
            SimConfig::default()
        );
    }

    #[test]
    fn errors_name_the_field() {
        let err = SimConfig::from_toml_str("[model]\ndt_secs = -1.0\n").unwrap_err();
        assert!(err.to_string().contains("model.dt_secs"), "{err}");
        let err = SimConfig::from_toml_str("[model]\nmass = 2.0\n").unwrap_err();
        assert!(err.to_string().contains("mass"), "{err}");
        let err = SimConfig::from_toml_str("[world]\nhit_radius_m = \"big\"\n").unwrap_err();
        assert!(err.to_string().contains("hit_radius_m"), "{err}");
    }
}
