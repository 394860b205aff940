//! The trainer's TOML configuration. Every table is optional and every field defaults to the
//! seed's or the report's value:
//!
//! ```toml
//! [model]      # the flight model: see vehicle_sim::ModelParams
//! [world]      # bounds and hit radius: see vehicle_sim::World
//! [heuristic]  # ky = 1.0, kx = 0.5, abs_pitch_delta = 0.1, abs_thrust_delta = 0.3
//! [eval]       # duration_secs = 120.0, divergence_radius_m = 10.0, look_ahead = 8
//! [targets]    # half_width_m = 0.65, half_height_m = 0.4 (generated sets)
//! [qlearn]     # Q-learning: see trainer::qlearn::QLearnConfig (with [qlearn.rewards],
//!              # [qlearn.spec], [qlearn.spec.actions])
//! [neuro]      # neuroevolution: see trainer::neuro::NeuroConfig (with [neuro.rewards])
//! [distill]    # DAgger from the expert: see trainer::distill::DistillConfig (with
//!              # [distill.teacher], an expert's planner)
//! ```

use std::path::Path;

use policy::HeuristicGains;
use serde::{Deserialize, Serialize};
use vehicle_sim::model::ModelParams;
use vehicle_sim::targets::TargetArea;
use vehicle_sim::{SimConfig, World};

use crate::distill::DistillConfig;
use crate::error::ConfigError;
use crate::eval::EvalSettings;
use crate::neuro::NeuroConfig;
use crate::qlearn::QLearnConfig;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainerConfig {
    pub model: ModelParams,
    pub world: World,
    pub heuristic: HeuristicGains,
    pub eval: EvalSettings,
    pub targets: TargetArea,
    pub qlearn: QLearnConfig,
    pub neuro: NeuroConfig,
    pub distill: DistillConfig,
}

impl TrainerConfig {
    /// Reads and validates a config file; `None` gives the defaults.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        let Some(path) = path else {
            return Ok(Self::default());
        };
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|source| ConfigError::File {
            path: path.to_path_buf(),
            source: Box::new(source),
        })
    }

    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text)?;
        config.sim().validate()?;
        config.heuristic.validate()?;
        config.qlearn.validate()?;
        config.neuro.validate()?;
        config.distill.validate()?;
        ConfigError::positive("eval.duration_secs", config.eval.duration_secs)?;
        if config.eval.look_ahead > policy::MAX_LOOK_AHEAD {
            return Err(ConfigError::Invalid(format!(
                "field `eval.look_ahead` = {}: at most {}",
                config.eval.look_ahead,
                policy::MAX_LOOK_AHEAD
            )));
        }
        Ok(config)
    }

    /// The flight model and world, as the simulator takes them.
    pub fn sim(&self) -> SimConfig {
        SimConfig {
            model: self.model,
            world: self.world,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_config_is_the_seed_and_the_report() {
        assert_eq!(
            TrainerConfig::from_toml_str("").unwrap(),
            TrainerConfig::default()
        );
    }

    #[test]
    fn unknown_fields_are_refused_by_name() {
        let err = TrainerConfig::from_toml_str("[heuristic]\nkz = 1.0\n").unwrap_err();
        assert!(format!("{err:#}").contains("kz"), "{err:#}");
    }
}
