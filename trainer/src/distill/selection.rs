//! What is kept: every network a stage offers (each round's, each fine-tuning checkpoint's)
//! flies the same selection flights, and the first with the most hits is kept. The validation
//! sets are flown beside them and reported, never used to choose.

use policy::{Feature, MlpPolicy};
use rayon::prelude::*;
use vehicle_sim::targets::{TargetArea, generate_with};
use vehicle_sim::{SimConfig, Target};

use super::regress::Regressor;
use crate::benchmark::{EVALUATION_SET_SIZE, VALIDATION_SEEDS};
use crate::error::ConfigError;
use crate::eval::{EvalSettings, fly};
use crate::streams;

/// Where an offered network comes from.
#[derive(Debug, Clone, Copy)]
pub(super) enum Source {
    Round(usize),
    /// A fine-tuning generation, counted from 1.
    Generation(u64),
}

/// The network kept so far.
struct Kept {
    round: usize,
    generation: Option<u64>,
    hits: usize,
    /// Parameters on standardised inputs, as [`Regressor::mlp_with`] takes them.
    parameters: Vec<f32>,
}

/// How an offered network flew.
pub(super) struct Scored {
    /// Hits summed over the selection flights.
    pub total: usize,
    /// Hits per validation set.
    pub validation: Vec<usize>,
}

/// The selection flights, the validation sets, everything scored on them and the keep-the-best
/// rule.
pub(super) struct Selection<'a> {
    sim: &'a SimConfig,
    /// `sim` in still air: the world of the first `calm_flights` selection flights.
    calm: SimConfig,
    calm_flights: usize,
    features: &'a [Feature],
    flights: Vec<Vec<Target>>,
    validation: Vec<Vec<Target>>,
    settings: EvalSettings,
    kept: Option<Kept>,
    /// Selection hits (summed) of every network offered, in order.
    pub selection_hits: Vec<usize>,
    /// Validation hits (per set) of the same networks.
    pub validation_hits: Vec<Vec<usize>>,
    /// Model steps flown by the scoring.
    pub steps: u64,
}

impl<'a> Selection<'a> {
    /// `count` selection flights drawn from the seed's selection stream (before any training
    /// target, so those do not depend on how many there are), and the validation sets. A
    /// share `calm_share` of the selection flights (rounded) is flown in still air, so that a
    /// run teaching both worlds keeps the network that flies both.
    pub fn new(
        seed: u64,
        count: usize,
        calm_share: f64,
        sim: &'a SimConfig,
        features: &'a [Feature],
        area: TargetArea,
    ) -> Self {
        let mut rng = streams::rng(seed, streams::DISTILL_SELECTION);
        let flights = (0..count)
            .map(|_| generate_with(&mut rng, EVALUATION_SET_SIZE, area))
            .collect();
        let validation = VALIDATION_SEEDS
            .iter()
            .map(|&seed| vehicle_sim::targets::generate(seed, EVALUATION_SET_SIZE, area))
            .collect();
        Self {
            sim,
            calm: SimConfig {
                disturbances: vehicle_sim::Disturbances::CALM,
                ..*sim
            },
            calm_flights: (calm_share * count as f64).round() as usize,
            features,
            flights,
            validation,
            settings: EvalSettings::default(),
            kept: None,
            selection_hits: Vec::new(),
            validation_hits: Vec::new(),
            steps: 0,
        }
    }

    /// The length of a selection flight in steps (the curve's points are scaled to it).
    pub fn flight_steps(&self) -> u64 {
        crate::eval::step_count(self.settings.duration_secs, self.sim.model.dt_secs)
    }

    /// Flies `net` with `parameters` on the selection flights and the validation sets, keeps
    /// it if it hits more than every network before it, and records its figures.
    pub fn offer(
        &mut self,
        net: &Regressor,
        parameters: &[f32],
        source: Source,
    ) -> Result<Scored, ConfigError> {
        let mlp = net.mlp_with(parameters).ok_or_else(|| {
            ConfigError::Invalid(
                "distill: training made a parameter non-finite (lower distill.learning_rate)"
                    .into(),
            )
        })?;
        let student = MlpPolicy::new(mlp, self.features.to_vec())
            .map_err(|e| ConfigError::Invalid(format!("distill: {e}")))?;
        let mut flown: Vec<usize> = self
            .flights
            .iter()
            .chain(&self.validation)
            .enumerate()
            .collect::<Vec<_>>()
            .par_iter()
            .map(|&(index, set)| {
                let sim = if index < self.calm_flights {
                    &self.calm
                } else {
                    self.sim
                };
                fly(&mut student.clone(), sim, set, &self.settings).hits
            })
            .collect();
        let validation = flown.split_off(self.flights.len());
        self.steps += self.flight_steps() * (self.flights.len() + self.validation.len()) as u64;
        let total: usize = flown.iter().sum();
        if self.kept.as_ref().is_none_or(|kept| total > kept.hits) {
            // Rounds come first, so a generation always refines a kept round.
            let (round, generation) = match (source, &self.kept) {
                (Source::Round(round), _) => (round, None),
                (Source::Generation(generation), kept) => {
                    (kept.as_ref().map_or(0, |kept| kept.round), Some(generation))
                }
            };
            self.kept = Some(Kept {
                round,
                generation,
                hits: total,
                parameters: parameters.to_vec(),
            });
        }
        self.selection_hits.push(total);
        self.validation_hits.push(validation.clone());
        Ok(Scored { total, validation })
    }

    /// The kept network's parameters.
    pub fn kept_parameters(&self) -> Option<&[f32]> {
        self.kept.as_ref().map(|kept| kept.parameters.as_slice())
    }

    /// The round and the generation the kept network comes from.
    pub fn kept_from(&self) -> Option<(usize, Option<u64>)> {
        self.kept.as_ref().map(|kept| (kept.round, kept.generation))
    }
}
