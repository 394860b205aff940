//! Every hyper-parameter of neuroevolution, with the report's values as defaults.

use policy::neural::{Activation, Topology};
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// Rewards of a fitness flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NeuroRewards {
    /// Reward per target hit. Default 10.
    pub hit: f64,
    /// Penalty per metre of distance to the target, per second. Default 1.
    pub distance_per_m_s: f64,
    /// Penalty per second off screen. Default 0 (not in the report).
    pub out_of_bounds_per_s: f64,
    /// A flight ends early once its cumulative reward falls below this; the steps it did not
    /// fly are charged at the rate of its last step, so a drone that falls away fast scores
    /// lower than one that falls slowly (otherwise every early stop would tie). Default -100.
    pub early_stop_below: f64,
    /// Reward per metre closed on the current target in a step (the progress reward of the
    /// RL drone-racing work; the step after a hit, whose target is new, closes nothing). Default
    /// 0 (and then not written).
    #[serde(skip_serializing_if = "is_zero")]
    pub progress_per_m: f64,
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
}

impl Default for NeuroRewards {
    fn default() -> Self {
        Self {
            hit: 10.0,
            distance_per_m_s: 1.0,
            out_of_bounds_per_s: 0.0,
            early_stop_below: -100.0,
            progress_per_m: 0.0,
        }
    }
}

/// How a generation moves the parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Search {
    /// The report's: keep the best mutant if it beats the incumbent.
    RandomSearch,
    /// Antithetic evolution strategy with centred ranks and Adam (see the module doc).
    Es,
}

/// Every hyper-parameter of neuroevolution; defaults are the report's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NeuroConfig {
    /// Seed of the training stream (initial weights, mutations, targets). Default 1.
    pub seed: u64,
    /// Candidates per generation (n). Default 100.
    pub candidates: usize,
    /// Generations in all (g), shared by the restarts. Default 1,000.
    pub generations: u64,
    /// Restarts from new random parameters. Default 4 (250 generations each).
    pub restarts: u64,
    /// `random_search` (the report) or `es`. Default random_search.
    pub search: Search,
    /// Mutation half-width at the first generation of a restart (a); with `es`, the standard
    /// deviation of the Gaussian perturbations. Default 1.0.
    pub mutation_start: f64,
    /// Mutation half-width (`es`: standard deviation) at the last generation of a restart.
    /// Default 0.01.
    pub mutation_end: f64,
    /// `es` only: Adam's step size at the first generation of a restart, in parameter units.
    /// Default 0.01.
    pub es_learning_rate: f64,
    /// `es` only: Adam's step size at the last generation of a restart (geometric decay, as
    /// the mutation size). Default 0.01.
    pub es_learning_rate_end: f64,
    /// Networks each restart offers to the final selection: its last one, and with more, also
    /// the ones at evenly spaced generations of its second half. Default 1.
    pub checkpoints_per_restart: usize,
    /// Initial parameters are uniform in [-init_scale, init_scale]. Default 1.0.
    pub init_scale: f64,
    /// Model steps per fitness flight. Default 6,000 (60 s).
    pub episode_steps: u64,
    /// Training targets per flight. Default 100.
    pub targets_per_flight: usize,
    /// Fitness flights per candidate, each on its own targets (the same for every candidate of
    /// a generation), rewards summed. Default 1 (the report).
    pub flights_per_candidate: usize,
    /// Hidden units. Default 64.
    pub hidden: usize,
    /// Hidden activation, `sigmoid` (the report) or `tanh`. Default sigmoid.
    pub hidden_activation: Activation,
    /// Flights of 120 s on training-stream targets used to pick the best restart. Default 4.
    pub selection_flights: usize,
    /// Fitness flights act on states up to this many steps old: each flight draws its delay
    /// (the same for every candidate), so the network learns to fly on late data, as it does
    /// in real time after a stall. Default 0 (the report: the current state).
    pub max_delay_steps: usize,
    pub rewards: NeuroRewards,
}

impl Default for NeuroConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            candidates: 100,
            generations: 1_000,
            restarts: 4,
            search: Search::RandomSearch,
            mutation_start: 1.0,
            mutation_end: 0.01,
            es_learning_rate: 0.01,
            es_learning_rate_end: 0.01,
            checkpoints_per_restart: 1,
            init_scale: 1.0,
            episode_steps: 6_000,
            targets_per_flight: 100,
            flights_per_candidate: 1,
            hidden: 64,
            hidden_activation: Activation::Sigmoid,
            selection_flights: 4,
            max_delay_steps: 0,
            rewards: NeuroRewards::default(),
        }
    }
}

impl NeuroConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::at_least_one("neuro.candidates", self.candidates as u64)?;
        if self.search == Search::Es && self.candidates < 2 {
            return Err(ConfigError::Invalid(format!(
                "field `neuro.candidates` = {}: `es` flies pairs, so needs >= 2",
                self.candidates
            )));
        }
        ConfigError::at_least_one("neuro.restarts", self.restarts)?;
        ConfigError::at_least_one(
            "neuro.checkpoints_per_restart",
            self.checkpoints_per_restart as u64,
        )?;
        if self.generations < self.restarts {
            return Err(ConfigError::Invalid(format!(
                "field `neuro.generations` = {}: needs at least one per restart ({})",
                self.generations, self.restarts
            )));
        }
        ConfigError::at_least_one("neuro.hidden", self.hidden as u64)?;
        ConfigError::at_least_one("neuro.episode_steps", self.episode_steps)?;
        ConfigError::at_least_one("neuro.targets_per_flight", self.targets_per_flight as u64)?;
        ConfigError::at_least_one(
            "neuro.flights_per_candidate",
            self.flights_per_candidate as u64,
        )?;
        for (field, value) in [
            ("neuro.mutation_start", self.mutation_start),
            ("neuro.mutation_end", self.mutation_end),
            ("neuro.init_scale", self.init_scale),
            ("neuro.es_learning_rate", self.es_learning_rate),
            ("neuro.es_learning_rate_end", self.es_learning_rate_end),
        ] {
            ConfigError::positive(field, value)?;
        }
        Ok(())
    }

    pub(crate) fn topology(&self) -> Topology {
        Topology {
            hidden: self.hidden,
            hidden_activation: self.hidden_activation,
            ..Topology::REPORT
        }
    }
}
