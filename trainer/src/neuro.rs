//! Neuroevolution as in the report (section II.D): random search over the weights of the
//! 8-64-2 network. Each generation mutates the best parameters uniformly in [-a, a] into n
//! candidates, flies them all on the same training targets (the incumbent too, so it is
//! judged on the same flights), and keeps a candidate that beats the incumbent. The mutation
//! size a decays geometrically from `mutation_start` to `mutation_end` within each restart;
//! restarts begin from new random parameters and share the generation budget.

use autopilot::neural::{NeuralPolicy, Topology};
use autopilot::policy_file::{NeuralFile, Provenance};
use autopilot::{Network, Observation, Policy, PolicyFile};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vehicle_sim::targets::{Target, TargetArea, generate_with};
use vehicle_sim::{SimConfig, State, TargetQueue, step};

use crate::curve::CurvePoint;
use crate::progress::Progress;
use crate::qlearn::TRAINING_STREAM;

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
}

impl Default for NeuroRewards {
    fn default() -> Self {
        Self {
            hit: 10.0,
            distance_per_m_s: 1.0,
            out_of_bounds_per_s: 0.0,
            early_stop_below: -100.0,
        }
    }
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
    /// Mutation half-width at the first generation of a restart (a). Default 1.0.
    pub mutation_start: f64,
    /// Mutation half-width at the last generation of a restart. Default 0.01.
    pub mutation_end: f64,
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
    pub hidden_activation: autopilot::neural::Activation,
    /// Flights of 120 s on training-stream targets used to pick the best restart. Default 4.
    pub selection_flights: usize,
    pub rewards: NeuroRewards,
}

impl Default for NeuroConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            candidates: 100,
            generations: 1_000,
            restarts: 4,
            mutation_start: 1.0,
            mutation_end: 0.01,
            init_scale: 1.0,
            episode_steps: 6_000,
            targets_per_flight: 100,
            flights_per_candidate: 1,
            hidden: 64,
            hidden_activation: autopilot::neural::Activation::Sigmoid,
            selection_flights: 4,
            rewards: NeuroRewards::default(),
        }
    }
}

impl NeuroConfig {
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(self.candidates > 0, "field `neuro.candidates` must be >= 1");
        anyhow::ensure!(self.restarts > 0, "field `neuro.restarts` must be >= 1");
        anyhow::ensure!(
            self.generations >= self.restarts,
            "field `neuro.generations` = {}: needs at least one per restart ({})",
            self.generations,
            self.restarts
        );
        anyhow::ensure!(self.hidden > 0, "field `neuro.hidden` must be >= 1");
        anyhow::ensure!(
            self.episode_steps > 0,
            "field `neuro.episode_steps` must be >= 1"
        );
        anyhow::ensure!(
            self.targets_per_flight > 0,
            "field `neuro.targets_per_flight` must be >= 1"
        );
        anyhow::ensure!(
            self.flights_per_candidate > 0,
            "field `neuro.flights_per_candidate` must be >= 1"
        );
        for (field, value) in [
            ("neuro.mutation_start", self.mutation_start),
            ("neuro.mutation_end", self.mutation_end),
            ("neuro.init_scale", self.init_scale),
        ] {
            anyhow::ensure!(
                value.is_finite() && value > 0.0,
                "field `{field}` = {value}: must be > 0"
            );
        }
        Ok(())
    }

    fn topology(&self) -> Topology {
        Topology {
            hidden: self.hidden,
            hidden_activation: self.hidden_activation,
            ..Topology::REPORT
        }
    }
}

/// Cumulative reward of one flight and the steps it took (it may end early).
#[derive(Debug, Clone, Copy)]
pub struct Fitness {
    pub reward: f64,
    pub hits: usize,
    pub steps: u64,
}

/// Flies a network for up to `steps` and scores it with `rewards`.
pub fn fitness(
    network: &Network,
    sim: &SimConfig,
    targets: &[Target],
    steps: u64,
    rewards: &NeuroRewards,
) -> Fitness {
    let mut policy = NeuralPolicy::new(network.clone());
    let mut queue = TargetQueue::new(targets);
    let mut state = State::START;
    let dt = sim.model.dt_secs;
    let distance_weight = rewards.distance_per_m_s * dt;
    let out_of_bounds_weight = rewards.out_of_bounds_per_s * dt;
    let mut reward = 0.0;
    let mut flown = 0;
    while flown < steps {
        let target = queue.aim();
        let thrusts = policy.act(&Observation { state, target });
        state = step(&sim.model, &state, thrusts);
        flown += 1;
        if queue.update(&sim.world, &state) {
            reward += rewards.hit;
        }
        let (dx, dy) = (target.x_m - state.x_m, target.y_m - state.y_m);
        reward -= distance_weight * (dx * dx + dy * dy).sqrt();
        if !sim.world.in_bounds(&state) {
            reward -= out_of_bounds_weight;
        }
        if !state.is_finite() {
            reward = f64::NEG_INFINITY;
            break;
        }
        if reward < rewards.early_stop_below {
            let last_step = -distance_weight * (dx * dx + dy * dy).sqrt()
                - if sim.world.in_bounds(&state) {
                    0.0
                } else {
                    out_of_bounds_weight
                };
            reward += last_step * (steps - flown) as f64;
            break;
        }
    }
    Fitness {
        reward,
        hits: queue.hits(),
        steps: flown,
    }
}

/// The summed fitness of one network over several flights (hits and steps added up too).
pub fn flights_fitness(
    network: &Network,
    sim: &SimConfig,
    target_sets: &[Vec<Target>],
    steps: u64,
    rewards: &NeuroRewards,
) -> Fitness {
    target_sets.iter().fold(
        Fitness {
            reward: 0.0,
            hits: 0,
            steps: 0,
        },
        |total, targets| {
            let f = fitness(network, sim, targets, steps, rewards);
            Fitness {
                reward: total.reward + f.reward,
                hits: total.hits + f.hits,
                steps: total.steps + f.steps,
            }
        },
    )
}

/// A generator for one purpose: the stream number keeps every (restart, generation,
/// candidate) independent and reproducible whatever thread runs it.
fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// What training produced.
#[derive(Debug)]
pub struct NeuroOutcome {
    pub network: Network,
    pub curve: Vec<CurvePoint>,
    pub steps: u64,
    /// Training-stream selection hits of each restart's final network.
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
    let topology = config.topology();
    let count = topology.parameter_count();
    let per_restart = config.generations / config.restarts;
    // Stream layout: TRAINING_STREAM..: targets and initial weights; then one per candidate.
    let mut targets_rng = rng_for(config.seed, TRAINING_STREAM);
    let candidate_stream_base = TRAINING_STREAM + 1;
    let mut curve = Vec::new();
    let mut steps_total = 0u64;
    let mut finalists = Vec::new();
    let mut generation_index = 0u64;

    for restart in 0..config.restarts {
        let init = rng_for(
            config.seed,
            candidate_stream_base + restart * (per_restart + 1) * (config.candidates as u64 + 1),
        );
        let mut init = init;
        let mut best: Vec<f32> = (0..count)
            .map(|_| init.random_range(-config.init_scale..=config.init_scale) as f32)
            .collect();
        for generation in 0..per_restart {
            let fraction = if per_restart > 1 {
                generation as f64 / (per_restart - 1) as f64
            } else {
                1.0
            };
            let mutation = config.mutation_start
                * (config.mutation_end / config.mutation_start).powf(fraction);
            let target_sets: Vec<Vec<Target>> = (0..config.flights_per_candidate)
                .map(|_| generate_with(&mut targets_rng, config.targets_per_flight, area))
                .collect();
            let score = |network: &Network| {
                flights_fitness(
                    network,
                    sim,
                    &target_sets,
                    config.episode_steps,
                    &config.rewards,
                )
            };
            let stream0 = candidate_stream_base
                + (restart * (per_restart + 1) + generation + 1) * (config.candidates as u64 + 1);
            let incumbent = Network::new(topology, best.clone()).expect("parameters stay finite");
            let results: Vec<(Fitness, Option<Vec<f32>>)> = (0..=config.candidates)
                .into_par_iter()
                .map(|index| {
                    if index == 0 {
                        return (score(&incumbent), None);
                    }
                    let mut rng = rng_for(config.seed, stream0 + index as u64);
                    let half_width = mutation as f32;
                    let params: Vec<f32> = best
                        .iter()
                        .map(|p| p + rng.random_range(-half_width..=half_width))
                        .collect();
                    let network =
                        Network::new(topology, params.clone()).expect("parameters stay finite");
                    (score(&network), Some(params))
                })
                .collect();
            steps_total += results.iter().map(|(f, _)| f.steps).sum::<u64>();
            let incumbent_fitness = results[0].0;
            // The first of the best candidates (lowest index) wins ties: deterministic.
            let mut winner: Option<usize> = None;
            for (index, (f, _)) in results.iter().enumerate().skip(1) {
                let to_beat = winner.map_or(incumbent_fitness.reward, |w| results[w].0.reward);
                if f.reward > to_beat {
                    winner = Some(index);
                }
            }
            let (kept_fitness, improved) = match winner {
                Some(w) => (results[w].0, true),
                None => (incumbent_fitness, false),
            };
            if let Some(params) = winner.and_then(|w| results[w].1.as_ref()) {
                best.clone_from(params);
            }
            generation_index += 1;
            curve.push(CurvePoint {
                iteration: generation_index,
                mean_hits: kept_fitness.hits as f64,
                mean_reward: kept_fitness.reward,
                exploration: mutation,
            });
            progress.update(
                generation_index,
                &format!(
                    "restart {}/{}, fitness {:.1}, hits {}{}",
                    restart + 1,
                    config.restarts,
                    kept_fitness.reward,
                    kept_fitness.hits,
                    if improved { " *" } else { "" }
                ),
            );
        }
        finalists.push(Network::new(topology, best).expect("parameters stay finite"));
    }

    // Pick the restart that hits most on fresh training-stream flights of benchmark length.
    let selection_sets: Vec<Vec<Target>> = (0..config.selection_flights)
        .map(|_| generate_with(&mut targets_rng, 200, area))
        .collect();
    let benchmark_steps = crate::eval::step_count(120.0, sim.model.dt_secs);
    let selection_hits: Vec<usize> = finalists
        .par_iter()
        .map(|network| {
            selection_sets
                .iter()
                .map(|set| {
                    let mut policy = NeuralPolicy::new(network.clone());
                    crate::eval::fly(
                        &mut policy,
                        sim,
                        set,
                        &crate::eval::EvalSettings {
                            duration_secs: benchmark_steps as f64 * sim.model.dt_secs,
                            ..Default::default()
                        },
                    )
                    .hits
                })
                .sum()
        })
        .collect();
    steps_total += benchmark_steps * (config.selection_flights * finalists.len()) as u64;
    let best_restart = selection_hits
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))
        .map_or(0, |(i, _)| i);
    NeuroOutcome {
        network: finalists.swap_remove(best_restart),
        curve,
        steps: steps_total,
        restart_selection_hits: selection_hits,
    }
}

/// The policy file for a trained network.
pub fn policy_file(outcome: &NeuroOutcome, provenance: Provenance) -> PolicyFile {
    PolicyFile::Neural(NeuralFile::new(&outcome.network, provenance))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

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
        let sim = SimConfig::default();
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| train(&small(), &sim, TargetArea::default(), &Silent))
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
