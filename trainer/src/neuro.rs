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

use autopilot::neural::{NeuralPolicy, Topology};
use autopilot::policy_file::{NeuralFile, Provenance};
use autopilot::{Network, Observation, Policy, PolicyFile};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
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
    pub hidden_activation: autopilot::neural::Activation,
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
            hidden_activation: autopilot::neural::Activation::Sigmoid,
            selection_flights: 4,
            max_delay_steps: 0,
            rewards: NeuroRewards::default(),
        }
    }
}

impl NeuroConfig {
    pub fn validate(&self) -> anyhow::Result<()> {
        anyhow::ensure!(self.candidates > 0, "field `neuro.candidates` must be >= 1");
        anyhow::ensure!(
            self.search != Search::Es || self.candidates >= 2,
            "field `neuro.candidates` = {}: `es` flies pairs, so needs >= 2",
            self.candidates
        );
        anyhow::ensure!(self.restarts > 0, "field `neuro.restarts` must be >= 1");
        anyhow::ensure!(
            self.checkpoints_per_restart > 0,
            "field `neuro.checkpoints_per_restart` must be >= 1"
        );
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
            ("neuro.es_learning_rate", self.es_learning_rate),
            ("neuro.es_learning_rate_end", self.es_learning_rate_end),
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

/// One fitness flight: its targets, and how old the states the network sees are.
#[derive(Debug, Clone)]
pub struct FitnessFlight {
    pub targets: Vec<Target>,
    pub delay_steps: usize,
}

/// Flies a network for up to `steps` and scores it with `rewards`.
pub fn fitness(
    network: &Network,
    sim: &SimConfig,
    flight: &FitnessFlight,
    steps: u64,
    rewards: &NeuroRewards,
) -> Fitness {
    let mut policy = NeuralPolicy::new(network.clone());
    let mut queue = TargetQueue::new(&flight.targets);
    let mut state = State::START;
    // A ring of the last `delay_steps + 1` states; the network sees the oldest.
    let mut seen_states = vec![state; flight.delay_steps + 1];
    let dt = sim.model.dt_secs;
    let distance_weight = rewards.distance_per_m_s * dt;
    let out_of_bounds_weight = rewards.out_of_bounds_per_s * dt;
    let mut reward = 0.0;
    let mut flown = 0;
    while flown < steps {
        let target = queue.aim();
        let slot = flown as usize % seen_states.len();
        seen_states[slot] = state;
        let seen = seen_states[(slot + 1) % seen_states.len()];
        let thrusts = policy.act(&Observation {
            state: seen,
            target,
        });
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
    flights: &[FitnessFlight],
    steps: u64,
    rewards: &NeuroRewards,
) -> Fitness {
    flights.iter().fold(
        Fitness {
            reward: 0.0,
            hits: 0,
            steps: 0,
        },
        |total, flight| {
            let f = fitness(network, sim, flight, steps, rewards);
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
            let flights: Vec<FitnessFlight> = (0..config.flights_per_candidate)
                .map(|_| {
                    let targets = generate_with(&mut targets_rng, config.targets_per_flight, area);
                    // Drawn only when asked for, so the report's runs keep their targets.
                    let delay_steps = if config.max_delay_steps > 0 {
                        targets_rng.random_range(0..=config.max_delay_steps)
                    } else {
                        0
                    };
                    FitnessFlight {
                        targets,
                        delay_steps,
                    }
                })
                .collect();
            let score = |network: &Network| {
                flights_fitness(
                    network,
                    sim,
                    &flights,
                    config.episode_steps,
                    &config.rewards,
                )
            };
            let stream0 = candidate_stream_base
                + (restart * (per_restart + 1) + generation + 1) * (config.candidates as u64 + 1);
            let step = match config.search {
                Search::RandomSearch => {
                    random_search_step(config, topology, &mut best, mutation, stream0, &score)
                }
                Search::Es => es_step(
                    config.candidates / 2,
                    config.seed,
                    topology,
                    &mut best,
                    &mut adam,
                    (mutation, learning_rate),
                    stream0,
                    &score,
                ),
            };
            steps_total += step.steps;
            let (kept_fitness, improved) = (step.reported, step.improved);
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
            if is_checkpoint(generation, per_restart, config.checkpoints_per_restart) {
                finalists
                    .push(Network::new(topology, best.clone()).expect("parameters stay finite"));
            }
        }
    }

    // Keep the finalist (a restart's last network or a checkpoint) that hits most on fresh
    // training-stream flights of benchmark length.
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

/// What one generation did.
struct GenerationStep {
    /// Model steps flown.
    steps: u64,
    /// Fitness shown on the curve: the kept network's (random search), the mean's (ES).
    reported: Fitness,
    /// Random search: a candidate replaced the incumbent (ES: always false, the mean moves
    /// every generation).
    improved: bool,
}

/// The report's generation: n uniform mutants of `best`; the best of them replaces it if it
/// beats `best` on the same flights.
fn random_search_step(
    config: &NeuroConfig,
    topology: Topology,
    best: &mut Vec<f32>,
    mutation: f64,
    stream0: u64,
    score: &(dyn Fn(&Network) -> Fitness + Sync),
) -> GenerationStep {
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
            let network = Network::new(topology, params.clone()).expect("parameters stay finite");
            (score(&network), Some(params))
        })
        .collect();
    let steps = results.iter().map(|(f, _)| f.steps).sum::<u64>();
    let incumbent_fitness = results[0].0;
    // The first of the best candidates (lowest index) wins ties: deterministic.
    let mut winner: Option<usize> = None;
    for (index, (f, _)) in results.iter().enumerate().skip(1) {
        let to_beat = winner.map_or(incumbent_fitness.reward, |w| results[w].0.reward);
        if f.reward > to_beat {
            winner = Some(index);
        }
    }
    let reported = winner.map_or(incumbent_fitness, |w| results[w].0);
    if let Some(params) = winner.and_then(|w| results[w].1.as_ref()) {
        best.clone_from(params);
    }
    GenerationStep {
        steps,
        reported,
        improved: winner.is_some(),
    }
}

/// Adam's running moments (Kingma & Ba 2015), one per parameter.
struct Adam {
    first: Vec<f64>,
    second: Vec<f64>,
    steps: i32,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;
    const EPSILON: f64 = 1e-8;

    fn new(count: usize) -> Self {
        Self {
            first: vec![0.0; count],
            second: vec![0.0; count],
            steps: 0,
        }
    }

    /// Moves `params` up `gradient` by about `learning_rate` per parameter.
    fn ascend(&mut self, params: &mut [f32], gradient: &[f64], learning_rate: f64) {
        self.steps += 1;
        let correction1 = 1.0 - Self::BETA1.powi(self.steps);
        let correction2 = 1.0 - Self::BETA2.powi(self.steps);
        for (i, (p, g)) in params.iter_mut().zip(gradient).enumerate() {
            self.first[i] = Self::BETA1 * self.first[i] + (1.0 - Self::BETA1) * g;
            self.second[i] = Self::BETA2 * self.second[i] + (1.0 - Self::BETA2) * g * g;
            let first = self.first[i] / correction1;
            let second = self.second[i] / correction2;
            *p += (learning_rate * first / (second.sqrt() + Self::EPSILON)) as f32;
        }
    }
}

/// Centred ranks in [-0.5, 0.5] (ties broken by index): the ES weights, immune to the scale
/// and outliers of the raw rewards.
fn centred_ranks(rewards: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..rewards.len()).collect();
    order.sort_by(|&a, &b| rewards[a].total_cmp(&rewards[b]).then(a.cmp(&b)));
    let mut ranks = vec![0.0; rewards.len()];
    let top = (rewards.len().max(2) - 1) as f64;
    for (rank, index) in order.into_iter().enumerate() {
        ranks[index] = rank as f64 / top - 0.5;
    }
    ranks
}

/// One ES generation: n/2 antithetic pairs around `mean` (plus the mean itself, flown for the
/// curve), then an Adam step along the rank-weighted perturbations.
#[allow(
    clippy::too_many_arguments,
    reason = "one generation's whole context, called once"
)]
fn es_step(
    pairs: usize,
    seed: u64,
    topology: Topology,
    mean: &mut [f32],
    adam: &mut Adam,
    (sigma, learning_rate): (f64, f64),
    stream0: u64,
    score: &(dyn Fn(&Network) -> Fitness + Sync),
) -> GenerationStep {
    let count = mean.len();
    // One perturbation per pair, drawn once (each is used by both signs and the gradient).
    let noises: Vec<Vec<f64>> = (0..pairs)
        .map(|pair| {
            let mut rng = rng_for(seed, stream0 + 1 + pair as u64);
            (0..count).map(|_| rng.sample(StandardNormal)).collect()
        })
        .collect();
    let flown: Vec<Fitness> = (0..=2 * pairs)
        .into_par_iter()
        .map(|index| {
            if index == 0 {
                let network =
                    Network::new(topology, mean.to_vec()).expect("parameters stay finite");
                return score(&network);
            }
            let sign = if index % 2 == 1 { 1.0 } else { -1.0 };
            let epsilon = &noises[(index - 1) / 2];
            let params: Vec<f32> = mean
                .iter()
                .zip(epsilon)
                .map(|(&p, &e)| (f64::from(p) + sign * sigma * e) as f32)
                .collect();
            score(&Network::new(topology, params).expect("parameters stay finite"))
        })
        .collect();
    let steps = flown.iter().map(|f| f.steps).sum::<u64>();
    // A diverged flight scores -inf; ranks order it last without poisoning the arithmetic.
    let ranks = centred_ranks(&flown[1..].iter().map(|f| f.reward).collect::<Vec<_>>());
    let mut gradient = vec![0.0f64; count];
    for (pair, epsilon) in noises.iter().enumerate() {
        let weight = ranks[2 * pair] - ranks[2 * pair + 1];
        if weight == 0.0 {
            continue;
        }
        for (g, e) in gradient.iter_mut().zip(epsilon) {
            *g += weight * e;
        }
    }
    let scale = 1.0 / (2.0 * pairs as f64 * sigma);
    gradient.iter_mut().for_each(|g| *g *= scale);
    adam.ascend(mean, &gradient, learning_rate);
    GenerationStep {
        steps,
        reported: flown[0],
        improved: false,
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

    #[test]
    fn a_delayed_flight_sees_old_states_and_no_delay_is_the_benchmark_flight() {
        let sim = SimConfig::default();
        let topology = Topology::REPORT;
        let mut rng = rng_for(3, 0);
        let params = (0..topology.parameter_count())
            .map(|_| rng.random_range(-0.1..=0.1))
            .collect();
        let network = Network::new(topology, params).unwrap();
        let targets = generate_with(&mut rng, 50, TargetArea::default());
        // Rewards that count hits only, and no early stop: fitness hits = benchmark hits.
        let rewards = NeuroRewards {
            hit: 1.0,
            distance_per_m_s: 0.0,
            out_of_bounds_per_s: 0.0,
            early_stop_below: f64::NEG_INFINITY,
        };
        let fly_with = |delay_steps, rewards: &NeuroRewards| {
            let flight = FitnessFlight {
                targets: targets.clone(),
                delay_steps,
            };
            fitness(&network, &sim, &flight, 3_000, rewards)
        };
        let fly = |delay_steps| fly_with(delay_steps, &rewards);
        let mut policy = NeuralPolicy::new(network.clone());
        let settings = crate::eval::EvalSettings {
            duration_secs: 30.0,
            ..Default::default()
        };
        let benchmark = crate::eval::fly(&mut policy, &sim, &targets, &settings);
        assert_eq!(fly(0).hits, benchmark.hits);
        assert_eq!(fly(0).reward, benchmark.hits as f64);
        // Distances tell two trajectories apart even when neither hits anything.
        let by_distance = NeuroRewards {
            distance_per_m_s: 1.0,
            ..rewards
        };
        assert_ne!(
            fly_with(0, &by_distance).reward.to_bits(),
            fly_with(20, &by_distance).reward.to_bits()
        );
    }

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

    #[test]
    fn centred_ranks_span_minus_half_to_half_whatever_the_scale() {
        let ranks = centred_ranks(&[3.0, f64::NEG_INFINITY, 1e9, 3.0]);
        let expected = [-1.0 / 6.0, -0.5, 0.5, 1.0 / 6.0];
        for (rank, want) in ranks.iter().zip(expected) {
            assert!((rank - want).abs() < 1e-12, "{ranks:?}");
        }
    }

    #[test]
    fn es_climbs_a_known_gradient() {
        // Fitness = -(distance of the parameters from 0.3): ES should move every one towards it.
        let topology = Topology {
            hidden: 2,
            ..Topology::REPORT
        };
        let count = topology.parameter_count();
        let mut mean = vec![0.0f32; count];
        let mut adam = Adam::new(count);
        let score = |network: &Network| Fitness {
            reward: -network
                .parameters()
                .iter()
                .map(|&p| (f64::from(p) - 0.3).powi(2))
                .sum::<f64>(),
            hits: 0,
            steps: 1,
        };
        for generation in 0..300 {
            es_step(
                20,
                7,
                topology,
                &mut mean,
                &mut adam,
                (0.05, 0.01),
                generation * 100,
                &score,
            );
        }
        assert!(mean.iter().all(|&p| (p - 0.3).abs() < 0.05), "{mean:?}");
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
