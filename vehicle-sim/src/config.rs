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
//!
//! [disturbances]   # calm: see vehicle_sim::disturbance and docs/disturbances.md
//! seed = 0
//! [disturbances.wind]
//! mean_x_mps = 0.0
//! gust_sigma_mps = 0.0
//! ```

use serde::{Deserialize, Serialize};

use crate::disturbance::Disturbances;
use crate::model::ModelParams;
use crate::world::World;

/// The `[model]`, `[world]` and `[disturbances]` tables. Other programs embed these tables in
/// their own configs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub model: ModelParams,
    pub world: World,
    /// Off (calm) by default: the seed's world.
    pub disturbances: Disturbances,
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum SimConfigError {
    // The source is printed by the error chain, once.
    #[error("--disturbances {arg}: not a preset ({presets}) and not a readable file")]
    DisturbancesArg {
        arg: String,
        presets: String,
        source: std::io::Error,
    },
    #[error("disturbances file {path}")]
    DisturbancesFile {
        path: String,
        source: Box<SimConfigError>,
    },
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
        self.world.validate()?;
        self.disturbances.validate()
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

impl Disturbances {
    /// The `[disturbances]` table's fields as TOML text (`seed`, `[wind]`, `[motors]`,
    /// `[sensors]`, `[vehicle]`), validated; absent fields are calm.
    pub fn from_toml_str(text: &str) -> Result<Self, SimConfigError> {
        let disturbances: Disturbances = toml::from_str(text)?;
        disturbances.validate()?;
        Ok(disturbances)
    }

    /// What `--disturbances PRESET|FILE` names: a preset, else a file of the table's fields.
    /// The one place the binaries read it (a config file's reading, like `--config`'s).
    pub fn from_arg(arg: &str) -> Result<Self, SimConfigError> {
        if let Some(preset) = Self::preset(arg) {
            return Ok(preset);
        }
        let text =
            std::fs::read_to_string(arg).map_err(|source| SimConfigError::DisturbancesArg {
                arg: arg.to_owned(),
                presets: crate::disturbance::PRESETS.join(", "),
                source,
            })?;
        Self::from_toml_str(&text).map_err(|source| SimConfigError::DisturbancesFile {
            path: arg.to_owned(),
            source: Box::new(source),
        })
    }

    pub fn validate(&self) -> Result<(), SimConfigError> {
        let non_negative = [
            ("disturbances.wind.gust_sigma_mps", self.wind.gust_sigma_mps),
            ("disturbances.wind.gust_tau_secs", self.wind.gust_tau_secs),
            ("disturbances.motors.lag_tau_secs", self.motors.lag_tau_secs),
            ("disturbances.motors.noise_sigma", self.motors.noise_sigma),
            (
                "disturbances.sensors.position_sigma_m",
                self.sensors.position_sigma_m,
            ),
            (
                "disturbances.sensors.velocity_sigma_mps",
                self.sensors.velocity_sigma_mps,
            ),
            (
                "disturbances.sensors.pitch_sigma_rad",
                self.sensors.pitch_sigma_rad,
            ),
            (
                "disturbances.sensors.pitch_rate_sigma_radps",
                self.sensors.pitch_rate_sigma_radps,
            ),
            (
                "disturbances.sensors.position_bias_m",
                self.sensors.position_bias_m,
            ),
            (
                "disturbances.sensors.velocity_bias_mps",
                self.sensors.velocity_bias_mps,
            ),
            (
                "disturbances.sensors.pitch_bias_rad",
                self.sensors.pitch_bias_rad,
            ),
            (
                "disturbances.sensors.pitch_rate_bias_radps",
                self.sensors.pitch_rate_bias_radps,
            ),
            (
                "disturbances.sensors.bias_tau_secs",
                self.sensors.bias_tau_secs,
            ),
        ];
        for (field, value) in non_negative {
            check(field, value, value >= 0.0, "must be >= 0")?;
        }
        check(
            "disturbances.wind.mean_x_mps",
            self.wind.mean_x_mps,
            true,
            "must be finite",
        )?;
        check(
            "disturbances.wind.mean_y_mps",
            self.wind.mean_y_mps,
            true,
            "must be finite",
        )?;
        let spreads = [
            ("disturbances.motors.gain_spread", self.motors.gain_spread),
            ("disturbances.vehicle.mass_spread", self.vehicle.mass_spread),
            ("disturbances.vehicle.drag_spread", self.vehicle.drag_spread),
            ("disturbances.vehicle.arm_spread", self.vehicle.arm_spread),
        ];
        for (field, value) in spreads {
            check(
                field,
                value,
                (0.0..1.0).contains(&value),
                "must be in [0, 1)",
            )?;
        }
        Ok(())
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

    /// `--disturbances` names the presets when it is neither a preset nor a file, and the file
    /// and the field when the file is wrong; each cause once in the chain.
    #[test]
    fn a_disturbances_argument_is_a_preset_or_a_file_named_in_errors() {
        assert_eq!(
            Disturbances::from_arg("storm").unwrap(),
            Disturbances::preset("storm").unwrap()
        );
        let err = Disturbances::from_arg("hurricane").unwrap_err();
        assert!(err.to_string().contains("hurricane") && err.to_string().contains("breeze"));
        let dir = std::env::temp_dir().join(format!("disturbances-arg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("bad.toml");
        std::fs::write(&file, "[motors]\ngain_spread = 2.0\n").unwrap();
        let err = Disturbances::from_arg(file.to_str().unwrap()).unwrap_err();
        let source = std::error::Error::source(&err).map(ToString::to_string);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(err.to_string().contains("bad.toml"), "{err}");
        assert!(
            !err.to_string().contains("gain_spread"),
            "the cause is the source's: {err}"
        );
        assert!(
            source.is_some_and(|s| s.contains("disturbances.motors.gain_spread")),
            "{err:?}"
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
        let err =
            SimConfig::from_toml_str("[disturbances.vehicle]\nmass_spread = 1.5\n").unwrap_err();
        assert!(
            err.to_string().contains("disturbances.vehicle.mass_spread"),
            "{err}"
        );
        let err =
            SimConfig::from_toml_str("[disturbances.wind]\ngust_sigma_mps = -1\n").unwrap_err();
        assert!(err.to_string().contains("gust_sigma_mps"), "{err}");
    }
}
