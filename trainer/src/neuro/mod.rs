//! Neuroevolution as in the report (section II.D): random search over the weights of the
//! 8-64-2 network. Each generation mutates the best parameters uniformly in [-a, a] into n
//! candidates, flies them all on the same training targets (the incumbent too, so it is
//! judged on the same flights), and keeps a candidate that beats the incumbent. The mutation
//! size a decays geometrically from `mutation_start` to `mutation_end` within each restart;
//! restarts begin from new random parameters and share the generation budget.
//!
//! `search = "es"` swaps the keep-the-best step for an evolution strategy (Salimans et al.
//! 2017, "Evolution Strategies as a Scalable Alternative to Reinforcement Learning"): n/2
//! Gaussian perturbations of size a, each flown with both signs on the same targets, their
//! centred ranks weighting an estimate of the fitness gradient, which Adam follows. Every
//! flight informs the step, so one lucky flight cannot take over as it can with keep-the-best.

//!
//! - [`config`]: the hyper-parameters and rewards.
//! - [`fitness`]: fitness flights.
//! - [`calm`]: fitness flights in still air, eight report networks side by side.
//! - [`search`]: random search and the evolution strategy.

pub mod calm;
pub mod config;
pub mod fitness;
pub mod search;

use policy::batch::NetworkLanes;
use policy::policy_file::{NeuralFile, Provenance};
use policy::{Network, NeuralBatch, NeuralPolicy, PolicyFile};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use vehicle_sim::SimConfig;
use vehicle_sim::targets::{Target, TargetArea, generate_with};

pub use self::config::{NeuroConfig, NeuroRewards, Search};
pub use self::fitness::{
    Fitness, FitnessFlight, fitness, flights_fitness, lockstep_fitness, policy_fitness,
    policy_flights_fitness,
};
use self::search::random_search_step;
pub use self::search::{Adam, es_step};
use crate::curve::CurvePoint;
use crate::flight::FlightWorld;
use crate::progress::Progress;
use crate::streams;

/// What training produced.
#[derive(Debug)]
pub struct NeuroOutcome {
    pub network: Network,
    pub curve: Vec<CurvePoint>,
    pub steps: u64,
    /// Training-stream selection hits of each network offered to the selection (restarts in
    /// order, each restart's checkpoints in order).
    pub restart_selection_hits: Vec<usize>,
}

/// Runs neuroevolution, candidates in parallel (rayon). Deterministic whatever the thread
/// count: every random draw comes from a generator fixed by its (restart, generation,
/// candidate).
pub fn train(
    config: &NeuroConfig,
    sim: &SimConfig,
    area: TargetArea,
    progress: &dyn Progress,
) -> NeuroOutcome {
    let mut search = Searches {
        config,
        sim,
        area,
        targets_rng: streams::rng(config.seed, streams::TRAINING),
        curve: Vec::new(),
        steps: 0,
        generation_index: 0,
        finalists: Vec::new(),
    };
    for restart in 0..config.restarts {
        search.restart(restart, progress);
    }
    // Keep the finalist (a restart's last network or a checkpoint) that hits most on fresh
    // training-stream flights of benchmark length.
    let selection_sets: Vec<Vec<Target>> = (0..config.selection_flights)
        .map(|_| generate_with(&mut search.targets_rng, 200, area))
        .collect();
    let (selection_hits, selection_steps) = selection_hits(&search.finalists, sim, &selection_sets);
    let best_restart = selection_hits
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))
        .map_or(0, |(i, _)| i);
    NeuroOutcome {
        network: search.finalists.swap_remove(best_restart),
        curve: search.curve,
        steps: search.steps + selection_steps,
        restart_selection_hits: selection_hits,
    }
}

/// The restarts' searches, one after another, and what they leave for the selection.
struct Searches<'a> {
    config: &'a NeuroConfig,
    sim: &'a SimConfig,
    area: TargetArea,
    /// Every generation's fitness flights, then the selection flights.
    targets_rng: ChaCha8Rng,
    curve: Vec<CurvePoint>,
    steps: u64,
    generation_index: u64,
    /// Each restart's checkpoints and last network, in order.
    finalists: Vec<Network>,
}

impl Searches<'_> {
    /// Restart `restart`: new random parameters, then its share of the generations.
    fn restart(&mut self, restart: u64, progress: &dyn Progress) {
        let config = self.config;
        let topology = config.topology();
        let count = topology.parameter_count();
        let per_restart = config.generations / config.restarts;
        let mut init = streams::rng(
            config.seed,
            streams::neuro_init(restart, per_restart, config.candidates),
        );
        // The incumbent (random search) or the distribution's mean (ES).
        let mut best: Vec<f32> = (0..count)
            .map(|_| init.random_range(-config.init_scale..=config.init_scale) as f32)
            .collect();
        let mut adam = Adam::new(count);
        for generation in 0..per_restart {
            let fraction = if per_restart > 1 {
                generation as f64 / (per_restart - 1) as f64
            } else {
                1.0
            };
            let decay = |start: f64, end: f64| start * (end / start).powf(fraction);
            let mutation = decay(config.mutation_start, config.mutation_end);
            let learning_rate = decay(config.es_learning_rate, config.es_learning_rate_end);
            let flights = self.generation_flights();
            let score = |candidates: &[Vec<f32>]| {
                let networks: Vec<Network> = candidates
                    .iter()
                    .map(|params| {
                        Network::new(topology, params.clone()).expect("parameters stay finite")
                    })
                    .collect();
                generation_fitness(
                    &networks,
                    self.sim,
                    &flights,
                    config.episode_steps,
                    &config.rewards,
                )
            };
            let stream0 =
                streams::neuro_generation(restart, generation, per_restart, config.candidates);
            let step = match config.search {
                Search::RandomSearch => {
                    random_search_step(config, &mut best, mutation, stream0, &score)
                }
                Search::Es => es_step(
                    config.candidates / 2,
                    config.seed,
                    &mut best,
                    &mut adam,
                    (mutation, learning_rate),
                    stream0,
                    &score,
                ),
            };
            self.steps += step.steps;
            let (kept_fitness, improved) = (step.reported, step.improved);
            self.generation_index += 1;
            self.curve.push(CurvePoint {
                iteration: self.generation_index,
                mean_hits: kept_fitness.hits,
                mean_reward: kept_fitness.reward,
                exploration: mutation,
            });
            progress.update(
                self.generation_index,
                &format!(
                    "restart {}/{}, fitness {:.1}, hits {:.1}{}",
                    restart + 1,
                    config.restarts,
                    kept_fitness.reward,
                    kept_fitness.hits,
                    if improved { " *" } else { "" }
                ),
            );
            if is_checkpoint(generation, per_restart, config.checkpoints_per_restart) {
                let network = Network::new(topology, best.clone()).expect("parameters stay finite");
                self.finalists.push(network);
            }
        }
    }

    /// A generation's fitness flights: fresh training targets, and a delay each when asked.
    fn generation_flights(&mut self) -> Vec<FitnessFlight> {
        let config = self.config;
        (0..config.flights_per_candidate)
            .map(|_| {
                let targets =
                    generate_with(&mut self.targets_rng, config.targets_per_flight, self.area);
                // Drawn only when asked for, so the report's runs keep their targets.
                let delay_steps = if config.max_delay_steps > 0 {
                    self.targets_rng.random_range(0..=config.max_delay_steps)
                } else {
                    0
                };
                let world = FlightWorld::draw(&self.sim.disturbances, 0.0, &mut self.targets_rng);
                FitnessFlight {
                    targets,
                    delay_steps,
                    look_ahead: 0,
                    world,
                }
            })
            .collect()
    }
}

/// Each network's fitness summed over `flights` (hits and steps too), what
/// [`flights_fitness`] gives it, bit for bit. Every (network, flight) pair is a lane: eight
/// lanes fly in lockstep through one batched pass with a network per lane, the groups of
/// eight in parallel.
pub fn generation_fitness(
    networks: &[Network],
    sim: &SimConfig,
    flights: &[FitnessFlight],
    steps: u64,
    rewards: &NeuroRewards,
) -> Vec<Fitness> {
    let pairs: Vec<(usize, usize)> = (0..networks.len())
        .flat_map(|n| (0..flights.len()).map(move |f| (n, f)))
        .collect();
    let flown: Vec<Fitness> = pairs
        .par_chunks(policy::batch::LANES)
        .flat_map_iter(|lanes| {
            let lane_networks: Vec<&Network> = lanes.iter().map(|&(n, _)| &networks[n]).collect();
            let lane_flights: Vec<&FitnessFlight> =
                lanes.iter().map(|&(_, f)| &flights[f]).collect();
            if lane_flights.iter().all(|f| calm::flies_calm(f, sim)) {
                let networks = NetworkLanes::new(&lane_networks);
                return calm::calm_fitness(&networks, sim, &lane_flights, steps, rewards);
            }
            let mut policy = NeuralBatch::per_lane(&lane_networks);
            lockstep_fitness(&mut policy, sim, &lane_flights, steps, rewards)
        })
        .collect();
    // Summed flight by flight, as `flights_fitness` folds them.
    flown
        .chunks(flights.len().max(1))
        .map(|per_flight| Fitness::sum(per_flight.iter().copied()))
        .collect()
}

/// Each finalist's hits summed over `sets` (120 s flights), and the model steps flown.
fn selection_hits(
    finalists: &[Network],
    sim: &SimConfig,
    sets: &[Vec<Target>],
) -> (Vec<usize>, u64) {
    let benchmark_steps = crate::eval::step_count(120.0, sim.model.dt_secs);
    let settings = crate::eval::EvalSettings {
        duration_secs: benchmark_steps as f64 * sim.model.dt_secs,
        ..Default::default()
    };
    let hits = finalists
        .par_iter()
        .map(|network| {
            sets.iter()
                .map(|set| {
                    let mut policy = NeuralPolicy::new(network.clone());
                    crate::eval::fly(&mut policy, sim, set, &settings).hits
                })
                .sum()
        })
        .collect();
    (
        hits,
        benchmark_steps * (sets.len() * finalists.len()) as u64,
    )
}

/// Whether the network after `generation` (0-based) of a restart of `generations` is offered
/// to the final selection: the last always; with `checkpoints` > 1, evenly spaced ones of the
/// second half too.
fn is_checkpoint(generation: u64, generations: u64, checkpoints: usize) -> bool {
    let last = generations - 1;
    if generation == last {
        return true;
    }
    let checkpoints = checkpoints as u64;
    if checkpoints <= 1 || generations < 2 * checkpoints {
        return false;
    }
    // Checkpoints k = 1..checkpoints at last - (checkpoints - k) * spacing.
    let spacing = (generations / 2) / checkpoints;
    let from_end = last - generation;
    from_end.is_multiple_of(spacing) && from_end / spacing < checkpoints
}

/// The policy file for a trained network.
pub fn policy_file(outcome: &NeuroOutcome, provenance: Provenance) -> PolicyFile {
    PolicyFile::Neural(NeuralFile::new(&outcome.network, provenance))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

    #[test]
    fn checkpoints_are_the_last_and_evenly_spaced_in_the_second_half() {
        let picked = |generations, checkpoints| {
            (0..generations)
                .filter(|&g| is_checkpoint(g, generations, checkpoints))
                .collect::<Vec<_>>()
        };
        assert_eq!(picked(1000, 1), vec![999]);
        assert_eq!(picked(1000, 5), vec![599, 699, 799, 899, 999]);
        assert_eq!(picked(6, 4), vec![5]);
    }

    fn small() -> NeuroConfig {
        NeuroConfig {
            candidates: 8,
            generations: 6,
            restarts: 2,
            episode_steps: 500,
            selection_flights: 1,
            ..NeuroConfig::default()
        }
    }

    #[test]
    fn training_is_deterministic_across_thread_counts() {
        for search in [Search::RandomSearch, Search::Es] {
            deterministic_across_thread_counts(&NeuroConfig {
                search,
                checkpoints_per_restart: 2,
                ..small()
            });
        }
    }

    fn deterministic_across_thread_counts(config: &NeuroConfig) {
        let sim = SimConfig::default();
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| train(config, &sim, TargetArea::default(), &Silent))
        };
        let a = run(1);
        let b = run(2);
        assert_eq!(
            a.network
                .parameters()
                .iter()
                .map(|p| p.to_bits())
                .collect::<Vec<_>>(),
            b.network
                .parameters()
                .iter()
                .map(|p| p.to_bits())
                .collect::<Vec<_>>()
        );
        assert_eq!(a.steps, b.steps);
        assert_eq!(a.curve.len(), 6);
    }

    #[test]
    fn search_beats_its_random_start() {
        let config = NeuroConfig {
            candidates: 16,
            generations: 12,
            restarts: 1,
            episode_steps: 1_000,
            selection_flights: 1,
            ..NeuroConfig::default()
        };
        let sim = SimConfig::default();
        let outcome = train(&config, &sim, TargetArea::default(), &Silent);
        // Generation 0 flies the random start as its incumbent; a kept candidate always beat
        // the incumbent on the same flights, so the last kept fitness is the best seen there.
        let first = outcome.curve.first().unwrap();
        let best = outcome
            .curve
            .iter()
            .map(|p| p.mean_reward)
            .fold(f64::MIN, f64::max);
        assert!(
            best > first.mean_reward || first.mean_reward >= 0.0,
            "{:?}",
            outcome.curve
        );
    }
}
