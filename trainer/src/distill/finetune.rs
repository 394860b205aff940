//! The evolution strategy from the kept round, on hits, in the regression's standardised
//! parameters (so one noise size suits every input); every `checkpoint_every` generations its
//! mean is offered to the same selection as the rounds' networks.

use policy::{Feature, MlpBatch, MlpPolicy};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use vehicle_sim::SimConfig;
use vehicle_sim::targets::{TargetArea, generate_with};

use super::DistillConfig;
use super::regress::Regressor;
use super::selection::{Selection, Source};
use crate::curve::CurvePoint;
use crate::error::ConfigError;
use crate::flight::FlightWorld;
use crate::neuro::{Adam, Fitness, FitnessFlight, es_step, lockstep_fitness};
use crate::progress::Progress;
use crate::streams;

/// What a fine-tuning run reads besides its config.
pub(super) struct Tuning<'a> {
    pub config: &'a DistillConfig,
    pub sim: &'a SimConfig,
    pub area: TargetArea,
    pub features: &'a [Feature],
    /// The network whose layout the parameters fill.
    pub net: &'a Regressor,
}

impl Tuning<'_> {
    /// Runs `finetune.generations` generations from `start`, drawing each generation's
    /// fitness flights from `targets_rng` (after the rounds' targets), adding a curve point and
    /// a progress report per generation. Returns the model steps flown.
    pub fn run(
        &self,
        start: &[f32],
        targets_rng: &mut ChaCha8Rng,
        selection: &mut Selection,
        curve: &mut Vec<CurvePoint>,
        progress: &dyn Progress,
    ) -> Result<u64, ConfigError> {
        let (config, tune) = (self.config, &self.config.finetune);
        let mut mean = start.to_vec();
        let mut adam = Adam::new(mean.len());
        let tune_steps = crate::eval::step_count(tune.flight_secs, self.sim.model.dt_secs);
        let stream_base = streams::distill_flight(config.rounds, 0, config.flights_per_round);
        // The fitness flights carry the upcoming targets the student reads and no more: the
        // features read the same numbers either way, and building eight per step is waste.
        let student_reads = Feature::look_ahead_of(self.features);
        let calm_share = tune.calm_share.unwrap_or(config.calm_share);
        let mut steps = 0;
        for generation in 0..tune.generations {
            let rate = super::geometric_rate(
                (tune.learning_rate, tune.learning_rate_end),
                generation,
                tune.generations,
            );
            let flights: Vec<FitnessFlight> = (0..tune.flights)
                .map(|_| {
                    let targets = generate_with(targets_rng, config.targets_per_flight, self.area);
                    let world = FlightWorld::draw(&self.sim.disturbances, calm_share, targets_rng);
                    FitnessFlight {
                        targets,
                        delay_steps: 0,
                        look_ahead: student_reads,
                        world,
                    }
                })
                .collect();
            let fitness = |candidates: &[Vec<f32>]| {
                candidates
                    .par_iter()
                    .map(|params| self.fitness(params, &flights, tune_steps))
                    .collect()
            };
            let stream0 = stream_base + generation * (tune.pairs as u64 + 1);
            let step = es_step(
                tune.pairs,
                config.seed,
                &mut mean,
                &mut adam,
                (tune.sigma, rate),
                stream0,
                &fitness,
            );
            steps += step.steps;
            let index = config.rounds as u64 + generation + 1;
            let mut message = format!(
                "ES generation {}: training hits {:.1}",
                generation + 1,
                step.reported.hits
            );
            if (generation + 1) % tune.checkpoint_every == 0 || generation + 1 == tune.generations {
                let scored =
                    selection.offer(self.net, &mean, Source::Generation(generation + 1))?;
                message += &format!(
                    ", selection hits {}, validation {:?}",
                    scored.total, scored.validation
                );
            }
            let validation_steps = selection.flight_steps();
            curve.push(CurvePoint {
                iteration: index,
                // At the selection flights' length (the rounds' points), so one axis fits both.
                mean_hits: step.reported.hits / tune.flights as f64 * validation_steps as f64
                    / tune_steps as f64,
                mean_reward: step.reported.reward / tune.flights as f64,
                exploration: tune.sigma,
            });
            progress.update(index, &message);
        }
        Ok(steps)
    }

    /// A candidate's fitness: the same flights for every candidate of a generation, flown
    /// in lockstep (one batched pass for all of them), summed in order as
    /// `policy_flights_fitness` sums them.
    fn fitness(&self, params: &[f32], flights: &[FitnessFlight], steps: u64) -> Fitness {
        let student = self
            .net
            .mlp_with(params)
            .and_then(|mlp| MlpPolicy::new(mlp, self.features.to_vec()).ok());
        let Some(student) = student else {
            return Fitness {
                reward: f64::NEG_INFINITY,
                ..Fitness::ZERO
            };
        };
        let mut batch = MlpBatch::new(&student, flights.len());
        let flights: Vec<&FitnessFlight> = flights.iter().collect();
        Fitness::sum(lockstep_fitness(
            &mut batch,
            self.sim,
            &flights,
            steps,
            &self.config.finetune.rewards,
        ))
    }
}
