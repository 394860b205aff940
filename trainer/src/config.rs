//! The trainer's TOML configuration. Every table is optional and every field defaults to the
//! seed's or the report's value:
//!
//! ```toml
//! [model]      # the flight model: see vehicle_sim::ModelParams
//! [world]      # bounds and hit radius: see vehicle_sim::World
//! [disturbances] # wind, motors, sensors, vehicle: see vehicle_sim::Disturbances (calm)
//! [heuristic]  # ky = 1.0, kx = 0.5, abs_pitch_delta = 0.1, abs_thrust_delta = 0.3
//! [eval]       # duration_secs = 120.0, divergence_radius_m = 10.0, look_ahead = 8,
//!              # start_state = { x_m, y_m, velocity_x_mps, ... } (default: at rest at home),
//!              # hold_at_last = false (true: hold at the set's last target once it is used up)
//! [targets]    # half_width_m = 0.65, half_height_m = 0.4 (generated sets)
//! [qlearn]     # Q-learning: see trainer::qlearn::QLearnConfig (with [qlearn.rewards],
//!              # [qlearn.spec], [qlearn.spec.actions])
//! [neuro]      # neuroevolution: see trainer::neuro::NeuroConfig (with [neuro.rewards])
//! [distill]    # DAgger from the expert: see trainer::distill::DistillConfig (with
//!              # [distill.teacher], an expert's planner; [distill.edge_targets];
//!              # [distill.finetune] and [distill.finetune.rewards], the evolution strategy after)
//! ```

use std::path::Path;

use policy::HeuristicGains;
use serde::{Deserialize, Serialize};
use vehicle_sim::model::ModelParams;
use vehicle_sim::targets::TargetArea;
use vehicle_sim::{Disturbances, SimConfig, World};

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
    pub disturbances: Disturbances,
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
        if let Some(start) = config.eval.start_state
            && !start.is_finite()
        {
            return Err(ConfigError::Invalid(format!(
                "field `eval.start_state` = {start:?}: must be finite"
            )));
        }
        Ok(config)
    }

    /// The flight model and world, as the simulator takes them.
    pub fn sim(&self) -> SimConfig {
        SimConfig {
            model: self.model,
            world: self.world,
            disturbances: self.disturbances,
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
    fn a_start_state_is_read_and_must_be_finite() {
        let text = "[eval.start_state]\nx_m = 0.1\ny_m = -0.2\nvelocity_x_mps = 0.0\n\
                    velocity_y_mps = 0.0\npitch_rad = 0.0\npitch_velocity_radps = 0.0\n";
        let start = TrainerConfig::from_toml_str(text).unwrap().eval.start_state;
        assert_eq!(start.map(|s| (s.x_m, s.y_m)), Some((0.1, -0.2)));
        let bad = text.replace("x_m = 0.1", "x_m = nan");
        let message = TrainerConfig::from_toml_str(&bad).unwrap_err().to_string();
        assert!(message.contains("eval.start_state"), "{message}");
    }

    #[test]
    fn holding_at_the_last_target_is_off_unless_asked() {
        assert!(!TrainerConfig::default().eval.hold_at_last);
        let config = TrainerConfig::from_toml_str("[eval]\nhold_at_last = true\n").unwrap();
        assert!(config.eval.hold_at_last);
    }

    #[test]
    fn unknown_fields_are_refused_by_name() {
        let err = TrainerConfig::from_toml_str("[heuristic]\nkz = 1.0\n").unwrap_err();
        assert!(format!("{err:#}").contains("kz"), "{err:#}");
    }
}
