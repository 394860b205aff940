//! `[distill]`: the teacher, the student, the DAgger schedule, the border targets and the
//! fine-tuning, with their defaults and their validation.

use policy::neural::Activation;
use policy::{Feature, PlannerConfig};
use rand::Rng;
use serde::{Deserialize, Serialize};
use vehicle_sim::Target;
use vehicle_sim::targets::TargetArea;

use super::regress::TRAINABLE;
use crate::error::ConfigError;
use crate::neuro::NeuroRewards;

/// `[distill.edge_targets]`: training targets near the border of the target area, where a
/// student that saw few of them circles a target or overshoots the screen's edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeTargets {
    /// Share of each training flight's targets drawn so, in [0, 1].
    pub share: f64,
    /// Width of the band along the area's border, m: such a target lies within it of one
    /// edge (x or y, the other coordinate anywhere), or of two (a corner), one in three each.
    pub band_m: f64,
}

impl EdgeTargets {
    pub(super) fn validate(&self, area: TargetArea) -> Result<(), ConfigError> {
        if !(0.0..=1.0).contains(&self.share) {
            return Err(ConfigError::Invalid(format!(
                "distill.edge_targets.share: {} is not in [0, 1]",
                self.share
            )));
        }
        let narrower_half_m = area.half_width_m.min(area.half_height_m);
        if !(self.band_m > 0.0 && self.band_m <= narrower_half_m) {
            return Err(ConfigError::Invalid(format!(
                "distill.edge_targets.band_m: {} is not in (0, {narrower_half_m}] m",
                self.band_m
            )));
        }
        Ok(())
    }

    /// Replaces `share` of `targets` (each by a draw) with border targets.
    pub(super) fn apply<R: Rng>(&self, rng: &mut R, targets: &mut [Target], area: TargetArea) {
        let border = |rng: &mut R, half: f64| {
            let inward = rng.random_range(0.0..=self.band_m);
            if rng.random_bool(0.5) {
                half - inward
            } else {
                inward - half
            }
        };
        for target in targets {
            if !rng.random_bool(self.share) {
                continue;
            }
            let (w, h) = (area.half_width_m, area.half_height_m);
            match rng.random_range(0..3) {
                0 => {
                    target.x_m = border(rng, w);
                    target.y_m = rng.random_range(-h..=h);
                }
                1 => {
                    target.x_m = rng.random_range(-w..=w);
                    target.y_m = border(rng, h);
                }
                _ => {
                    target.x_m = border(rng, w);
                    target.y_m = border(rng, h);
                }
            }
        }
    }
}

/// `[distill]`: the teacher, the student and the DAgger schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DistillConfig {
    /// Seed of the training targets, the initial weights, the shuffles and the mixing.
    pub seed: u64,
    /// The teacher's planner (`[distill.teacher]`, as an expert policy file's `planner`).
    /// Default: the expert's defaults seeing the next target, 128 samples x 4 iterations, 16
    /// elites.
    pub teacher: PlannerConfig,
    /// The network's inputs, as a policy file's `observation` names. Default: the offset to
    /// the target and to the next one, velocity, pitch, pitch rate and position (the edge).
    pub features: Vec<String>,
    /// Hidden layer widths. Default [64, 64].
    pub hidden: Vec<usize>,
    /// Hidden activation. Default tanh.
    pub hidden_activation: Activation,
    /// DAgger rounds (round 0: the teacher flies). Default 16.
    pub rounds: usize,
    /// Training flights per round. Default 24.
    pub flights_per_round: usize,
    /// Length of a training flight, s. Default 30.
    pub flight_secs: f64,
    /// Targets per training flight (more than any flight hits). Default 60.
    pub targets_per_flight: usize,
    /// Share of knots the teacher flies in round r: `teacher_share^r`. Default 0.5.
    pub teacher_share: f64,
    /// Each training flight's student sees states up to this many steps old (one delay per
    /// flight, drawn from its stream; the teacher labels the state the drone is in), so it
    /// learns to act on late states as real time hands them over. Default 0.
    pub max_delay_steps: usize,
    /// Each training flight starts with a hold at home of up to this long (drawn per flight):
    /// the autopilot holds there before a mission starts, so a network that cannot hover
    /// still would start its missions from wherever its circling left it. Default 3.
    pub hold_secs: f64,
    /// In a disturbed world, the share of training flights (labelling and fine-tuning) flown
    /// in still air instead, each flight's lot drawn from its stream, and of the selection
    /// flights (the first ones, rounded): one network taught and chosen in both worlds.
    /// Default 0 (and then not written).
    #[serde(skip_serializing_if = "is_zero")]
    pub calm_share: f64,
    /// The teacher plans on each labelling flight's motors: its `motor_lag_secs` is the
    /// flight's world's lag (0 in still air), and each knot it is told the thrusts the motors
    /// give (the commands flown, lagged), as an autopilot that knows its airframe is. The
    /// student is told neither. Default false (and then not written).
    #[serde(skip_serializing_if = "is_false")]
    pub teacher_knows_motors: bool,
    /// A flight ends when the drone is farther than this outside the screen, m. Default 0.3.
    pub abandon_outside_m: f64,
    /// Some of the training flights' targets drawn near the target area's border
    /// (`[distill.edge_targets]`). Default none (and then not written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub edge_targets: Option<EdgeTargets>,
    /// Passes over all data after each round. Default 20.
    pub epochs: usize,
    /// Minibatch size. Default 256.
    pub batch: usize,
    /// Adam's step size at each round's first epoch. Default 1e-3.
    pub learning_rate: f64,
    /// ... and at its last (geometric in between): the fit settles instead of ending on a
    /// noisy step. Default 1e-4.
    pub learning_rate_end: f64,
    /// 120 s flights on training-stream sets that pick the round kept. Default 8.
    pub selection_flights: usize,
    /// `[distill.finetune]`: the evolution strategy after the rounds (off by default).
    pub finetune: Finetune,
    /// A network file (an MLP of `layers` reading at most `teacher.look_ahead` upcoming
    /// targets) the teacher plans with as its guide: its closed-loop flight competes among each
    /// plan's samples (docs/trainer.md, the guided expert). Given the student's own
    /// earlier network, the student learns from a teacher that starts from what it flies.
    /// Default none; the trainer reads the file, `train` takes it as [`ExpertGuide`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub teacher_guide: Option<std::path::PathBuf>,
}

/// Fine-tuning of the kept round's network by the evolution strategy of [`crate::neuro`]
/// (antithetic pairs, centred ranks, Adam) on hit rewards, in the standardised parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Finetune {
    /// Generations. Default 0 (no fine-tuning).
    pub generations: u64,
    /// Antithetic pairs per generation. Default 32.
    pub pairs: usize,
    /// Standard deviation of the perturbations. Default 0.02.
    pub sigma: f64,
    /// Adam's step size at the first generation, parameter units. Default 0.002.
    pub learning_rate: f64,
    /// ... and at the last (geometric in between). Default 0.0005.
    pub learning_rate_end: f64,
    /// Fitness flights per candidate (the same for every candidate of a generation). Default 4.
    pub flights: usize,
    /// Length of a fitness flight, s. Default 30.
    pub flight_secs: f64,
    /// Generations between checkpoints offered to the selection. Default 25.
    pub checkpoint_every: u64,
    /// In a disturbed world, the share of fitness flights in still air. Default: `[distill]`
    /// `calm_share` (and then not written).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calm_share: Option<f64>,
    /// Rewards of a fitness flight. Default: 10 per hit, 1 per metre-second from the target,
    /// 5 per second off screen, early stop below -100 (and no progress reward).
    pub rewards: NeuroRewards,
}

impl Default for Finetune {
    fn default() -> Self {
        Self {
            generations: 0,
            pairs: 32,
            sigma: 0.02,
            learning_rate: 0.002,
            learning_rate_end: 0.0005,
            flights: 4,
            flight_secs: 30.0,
            checkpoint_every: 25,
            calm_share: None,
            rewards: NeuroRewards {
                out_of_bounds_per_s: 5.0,
                ..NeuroRewards::default()
            },
        }
    }
}

impl Finetune {
    fn validate(&self) -> Result<(), ConfigError> {
        for (field, value) in [("pairs", self.pairs), ("flights", self.flights)] {
            if value == 0 {
                return Err(ConfigError::Invalid(format!(
                    "field `distill.finetune.{field}`: must be >= 1"
                )));
            }
        }
        if self.checkpoint_every == 0 {
            return Err(ConfigError::Invalid(
                "field `distill.finetune.checkpoint_every`: must be >= 1".into(),
            ));
        }
        if let Some(share) = self.calm_share
            && !(0.0..=1.0).contains(&share)
        {
            return Err(ConfigError::Invalid(format!(
                "field `distill.finetune.calm_share`: {share} is not in [0, 1]"
            )));
        }
        ConfigError::positive("distill.finetune.sigma", self.sigma)?;
        ConfigError::positive("distill.finetune.learning_rate", self.learning_rate)?;
        ConfigError::positive("distill.finetune.learning_rate_end", self.learning_rate_end)?;
        ConfigError::positive("distill.finetune.flight_secs", self.flight_secs)
    }
}

impl Default for DistillConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            // Half the shipped expert's rollouts per plan (128 x 4): a round gets twice the
            // labels in the same time.
            teacher: PlannerConfig {
                samples: 128,
                iterations: 4,
                elites: 16,
                look_ahead: 1,
                ..PlannerConfig::default()
            },
            features: [
                "dx_m",
                "dy_m",
                "next_dx_m",
                "next_dy_m",
                "velocity_x_mps",
                "velocity_y_mps",
                "pitch_rad",
                "pitch_velocity_radps",
                "x_m",
                "y_m",
            ]
            .map(String::from)
            .to_vec(),
            hidden: vec![64, 64],
            hidden_activation: Activation::Tanh,
            rounds: 16,
            flights_per_round: 24,
            flight_secs: 30.0,
            targets_per_flight: 60,
            teacher_share: 0.5,
            max_delay_steps: 0,
            hold_secs: 3.0,
            calm_share: 0.0,
            teacher_knows_motors: false,
            abandon_outside_m: 0.3,
            edge_targets: None,
            epochs: 20,
            batch: 256,
            learning_rate: 1e-3,
            learning_rate_end: 1e-4,
            selection_flights: 8,
            finetune: Finetune::default(),
            teacher_guide: None,
        }
    }
}

impl DistillConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |field: &str, reason: String| {
            Err(ConfigError::Invalid(format!(
                "field `distill.{field}`: {reason}"
            )))
        };
        self.teacher
            .validate()
            .map_err(|e| ConfigError::Invalid(format!("distill.teacher: {e}")))?;
        if let Err(e) = Feature::parse_list(&self.features) {
            return invalid("features", e.to_string());
        }
        if self.features.is_empty() {
            return invalid("features", "needs at least one".into());
        }
        if self.hidden.contains(&0) {
            return invalid("hidden", format!("a layer of width 0 in {:?}", self.hidden));
        }
        if !TRAINABLE.contains(&self.hidden_activation) {
            return invalid(
                "hidden_activation",
                format!("{:?} cannot be trained here", self.hidden_activation),
            );
        }
        for (field, value) in [
            ("rounds", self.rounds),
            ("flights_per_round", self.flights_per_round),
            ("targets_per_flight", self.targets_per_flight),
            ("batch", self.batch),
            ("epochs", self.epochs),
            ("selection_flights", self.selection_flights),
        ] {
            if value == 0 {
                return invalid(field, "must be >= 1".into());
            }
        }
        ConfigError::positive("distill.flight_secs", self.flight_secs)?;
        ConfigError::positive("distill.learning_rate", self.learning_rate)?;
        ConfigError::positive("distill.learning_rate_end", self.learning_rate_end)?;
        ConfigError::positive("distill.abandon_outside_m", self.abandon_outside_m)?;
        if !(self.hold_secs.is_finite() && self.hold_secs >= 0.0) {
            return invalid("hold_secs", format!("{} is not a duration", self.hold_secs));
        }
        self.finetune.validate()?;
        if !(0.0..=1.0).contains(&self.teacher_share) {
            return invalid(
                "teacher_share",
                format!("{} is not in [0, 1]", self.teacher_share),
            );
        }
        if !(0.0..=1.0).contains(&self.calm_share) {
            return invalid(
                "calm_share",
                format!("{} is not in [0, 1]", self.calm_share),
            );
        }
        Ok(())
    }

    pub(super) fn parsed_features(&self) -> Vec<Feature> {
        Feature::parse_list(&self.features).unwrap_or_default()
    }

    /// Widths from the inputs to the two thrusts.
    pub fn layers(&self) -> Vec<usize> {
        let mut layers = vec![self.features.len()];
        layers.extend(&self.hidden);
        layers.push(2);
        layers
    }
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
}

fn is_false(value: &bool) -> bool {
    !*value
}
