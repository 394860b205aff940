//! Fitness flights: a network flies training targets (on states up to a few steps old if
//! asked) and is scored by its rewards.

use policy::{BatchPolicy, Network, NeuralPolicy, Policy};
use vehicle_sim::SimConfig;
use vehicle_sim::targets::Target;

use super::config::NeuroRewards;
use crate::flight::{Flight, FlightWorld, Flights, Step};

/// Cumulative reward of one flight and the steps it took (it may end early).
#[derive(Debug, Clone, Copy)]
pub struct Fitness {
    pub reward: f64,
    pub hits: usize,
    pub steps: u64,
}

impl Fitness {
    /// Nothing flown.
    pub const ZERO: Fitness = Fitness {
        reward: 0.0,
        hits: 0,
        steps: 0,
    };

    /// Several flights' fitness added up in order, from [`Fitness::ZERO`] (the order of the
    /// rewards' sum is part of the shipped results).
    pub fn sum(flights: impl IntoIterator<Item = Fitness>) -> Fitness {
        flights.into_iter().fold(Fitness::ZERO, |total, f| Fitness {
            reward: total.reward + f.reward,
            hits: total.hits + f.hits,
            steps: total.steps + f.steps,
        })
    }
}

/// One fitness flight: its targets, how old the states the network sees are, and how many
/// upcoming targets it is shown (0 for the report's network).
#[derive(Debug, Clone)]
pub struct FitnessFlight {
    pub targets: Vec<Target>,
    pub delay_steps: usize,
    pub look_ahead: usize,
    /// The disturbances it meets (domain randomisation: each flight its own wind, motors
    /// and vehicle, or still air).
    pub world: FlightWorld,
}

/// Flies a network for up to `steps` and scores it with `rewards`.
pub fn fitness(
    network: &Network,
    sim: &SimConfig,
    flight: &FitnessFlight,
    steps: u64,
    rewards: &NeuroRewards,
) -> Fitness {
    policy_fitness(
        &mut NeuralPolicy::new(network.clone()),
        sim,
        flight,
        steps,
        rewards,
    )
}

/// Flies any policy (from its reset state) for up to `steps` and scores it with `rewards`.
pub fn policy_fitness<P: Policy>(
    policy: &mut P,
    sim: &SimConfig,
    flight: &FitnessFlight,
    steps: u64,
    rewards: &NeuroRewards,
) -> Fitness {
    policy.reset();
    let mut scorer = Scorer::new(sim, steps, rewards);
    let mut flight = flight.flight(sim).estimating_wind(policy.reads_wind());
    if steps == 0 {
        return scorer.fitness(0);
    }
    loop {
        let step = flight.step(|observation| policy.act(observation));
        if !scorer.score(&step) {
            return scorer.fitness(flight.hits());
        }
    }
}

/// Flies lane `l` of a batched policy (from its reset state) on `flights[l]`, all in
/// lockstep, each for up to `steps`: each flight's fitness is what [`policy_fitness`] gives
/// it alone, bit for bit, however early the others stop.
pub fn lockstep_fitness<P: BatchPolicy + ?Sized>(
    policy: &mut P,
    sim: &SimConfig,
    flights: &[&FitnessFlight],
    steps: u64,
    rewards: &NeuroRewards,
) -> Vec<Fitness> {
    policy.reset();
    let mut scorers = vec![Scorer::new(sim, steps, rewards); flights.len()];
    let mut hits = vec![0; flights.len()];
    let reads_wind = policy.reads_wind();
    let mut lockstep = Flights::new(
        flights
            .iter()
            .map(|f| f.flight(sim).estimating_wind(reads_wind))
            .collect(),
    );
    let mut stopped = Vec::new();
    while steps > 0 && lockstep.any_flying() {
        lockstep.step(
            policy,
            #[inline(always)]
            |lane, flight, step| {
                if !scorers[lane].score(&step) {
                    hits[lane] = flight.hits();
                    stopped.push(lane);
                }
            },
        );
        for lane in stopped.drain(..) {
            lockstep.stop(lane);
        }
    }
    scorers
        .iter()
        .zip(hits)
        .map(|(scorer, hits)| scorer.fitness(hits))
        .collect()
}

impl FitnessFlight {
    pub(super) fn flight<'a>(&'a self, sim: &'a SimConfig) -> Flight<'a> {
        Flight::new(sim, &self.targets, self.delay_steps)
            .with_look_ahead(self.look_ahead)
            .in_world(self.world)
    }
}

/// The rewards as one step of `dt_secs` pays and charges them (the rates per second times
/// the step): the fitness flights' scorer, alone or eight lanes at a time (`neuro::calm`).
#[derive(Debug, Clone, Copy)]
pub(super) struct StepWeights {
    pub hit: f64,
    pub distance: f64,
    pub out_of_bounds: f64,
    pub progress_per_m: f64,
    pub early_stop_below: f64,
}

impl StepWeights {
    pub(super) fn new(sim: &SimConfig, rewards: &NeuroRewards) -> Self {
        let dt = sim.model.dt_secs;
        Self {
            hit: rewards.hit,
            distance: rewards.distance_per_m_s * dt,
            out_of_bounds: rewards.out_of_bounds_per_s * dt,
            progress_per_m: rewards.progress_per_m,
            early_stop_below: rewards.early_stop_below,
        }
    }

    /// Whether the distance is only multiplied by a zero weight: then its square gives the
    /// bits the root would (0 for any finite value, NaN for an infinite or NaN one), without
    /// a root to wait for every step.
    pub(super) fn root_free(&self) -> bool {
        self.distance == 0.0 && self.progress_per_m == 0.0
    }
}

/// A fitness flight's running score, step by step.
#[derive(Debug, Clone)]
struct Scorer {
    weights: StepWeights,
    steps: u64,
    reward: f64,
    flown: u64,
    /// The distance to the chased target before the step (none just after a hit).
    before_m: Option<f64>,
}

/// A square root out of line: inlined, the compiler takes it every step and keeps or drops it
/// afterwards, so the flights that skip it (no distance weight) would wait for it anyway.
#[inline(never)]
fn root(value: f64) -> f64 {
    value.sqrt()
}

impl Scorer {
    fn new(sim: &SimConfig, steps: u64, rewards: &NeuroRewards) -> Self {
        Self {
            weights: StepWeights::new(sim, rewards),
            steps,
            reward: 0.0,
            flown: 0,
            before_m: None,
        }
    }

    /// Adds a step (which left the drone in `step.state`); false once the flight is over.
    #[inline(always)]
    fn score(&mut self, step: &Step) -> bool {
        let (w, state) = (self.weights, &step.state);
        self.flown += 1;
        if step.hit {
            self.reward += w.hit;
        }
        let (dx, dy) = (step.target.x_m - state.x_m, step.target.y_m - state.y_m);
        let squared_m2 = dx * dx + dy * dy;
        let distance_m = if w.root_free() {
            squared_m2
        } else {
            root(squared_m2)
        };
        // Subtracted term by term: the order of these sums is part of the shipped results.
        self.reward -= w.distance * distance_m;
        if w.progress_per_m != 0.0 {
            if let Some(before_m) = self.before_m {
                self.reward += w.progress_per_m * (before_m - distance_m);
            }
            self.before_m = (!step.hit).then_some(distance_m);
        }
        if !step.in_bounds {
            self.reward -= w.out_of_bounds;
        }
        if !state.is_finite() {
            self.reward = f64::NEG_INFINITY;
            return false;
        }
        if self.reward < w.early_stop_below {
            let last_step =
                -w.distance * distance_m - if step.in_bounds { 0.0 } else { w.out_of_bounds };
            self.reward += last_step * (self.steps - self.flown) as f64;
            return false;
        }
        self.flown < self.steps
    }

    fn fitness(&self, hits: usize) -> Fitness {
        Fitness {
            reward: self.reward,
            hits,
            steps: self.flown,
        }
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
    policy_flights_fitness(
        &mut NeuralPolicy::new(network.clone()),
        sim,
        flights,
        steps,
        rewards,
    )
}

/// The summed fitness of any policy over several flights, each from its reset state.
pub fn policy_flights_fitness<P: Policy>(
    policy: &mut P,
    sim: &SimConfig,
    flights: &[FitnessFlight],
    steps: u64,
    rewards: &NeuroRewards,
) -> Fitness {
    Fitness::sum(
        flights
            .iter()
            .map(|flight| policy_fitness(policy, sim, flight, steps, rewards)),
    )
}

#[cfg(test)]
mod tests {
    use policy::Topology;
    use rand::Rng;
    use vehicle_sim::targets::{TargetArea, generate_with};

    use super::*;
    use crate::streams;

    #[test]
    fn a_delayed_flight_sees_old_states_and_no_delay_is_the_benchmark_flight() {
        let sim = SimConfig::default();
        let topology = Topology::REPORT;
        let mut rng = streams::rng(3, 0);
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
            progress_per_m: 0.0,
        };
        let fly_with = |delay_steps, rewards: &NeuroRewards| {
            let flight = FitnessFlight {
                targets: targets.clone(),
                delay_steps,
                look_ahead: 0,
                world: FlightWorld::AsConfigured,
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

    /// Lockstep flights of one network per lane, different delays and early stops (ragged:
    /// flights end at different steps), score what each scores alone, bit for bit.
    #[test]
    fn lockstep_flights_score_what_each_scores_alone() {
        let sim = SimConfig::default();
        let topology = Topology {
            hidden_activation: policy::neural::Activation::Tanh,
            ..Topology::REPORT
        };
        let mut rng = streams::rng(11, 0);
        // Eight: a group whose model steps are taken side by side.
        let networks: Vec<Network> = (0..8)
            .map(|n| {
                let scale = 0.05 + 0.15 * n as f32;
                let params = (0..topology.parameter_count())
                    .map(|_| rng.random_range(-scale..=scale))
                    .collect();
                Network::new(topology, params).unwrap()
            })
            .collect();
        let flights: Vec<FitnessFlight> = (0..8)
            .map(|f| FitnessFlight {
                targets: generate_with(&mut rng, 40, TargetArea::default()),
                delay_steps: f % 5,
                look_ahead: 0,
                world: FlightWorld::AsConfigured,
            })
            .collect();
        let rewards = NeuroRewards {
            early_stop_below: -2.0,
            ..NeuroRewards::default()
        };
        let steps = 2_000;
        let refs: Vec<&Network> = networks.iter().collect();
        let flight_refs: Vec<&FitnessFlight> = flights.iter().collect();
        let mut batch = policy::NeuralBatch::per_lane(&refs);
        let together = lockstep_fitness(&mut batch, &sim, &flight_refs, steps, &rewards);
        let mut lengths = Vec::new();
        for (lane, (network, flight)) in networks.iter().zip(&flights).enumerate() {
            let alone = fitness(network, &sim, flight, steps, &rewards);
            let got = together[lane];
            assert_eq!(
                (got.reward.to_bits(), got.hits, got.steps),
                (alone.reward.to_bits(), alone.hits, alone.steps),
                "lane {lane}"
            );
            lengths.push(alone.steps);
        }
        lengths.sort_unstable();
        lengths.dedup();
        assert!(
            lengths.len() > 1 && lengths[0] < steps,
            "ragged: {lengths:?}"
        );

        // One network on every lane: the shared batch, and the generation's sum per network.
        let mut shared = policy::NeuralBatch::shared(&networks[2], flights.len());
        let shared = lockstep_fitness(&mut shared, &sim, &flight_refs, steps, &rewards);
        for (lane, flight) in flights.iter().enumerate() {
            let alone = fitness(&networks[2], &sim, flight, steps, &rewards);
            assert_eq!(
                shared[lane].reward.to_bits(),
                alone.reward.to_bits(),
                "lane {lane}"
            );
        }
        let summed =
            crate::neuro::generation_fitness(&networks, &sim, &flights[..3], steps, &rewards);
        for (network, got) in networks.iter().zip(summed) {
            let alone = flights_fitness(network, &sim, &flights[..3], steps, &rewards);
            assert_eq!(
                (got.reward.to_bits(), got.hits, got.steps),
                (alone.reward.to_bits(), alone.hits, alone.steps)
            );
        }
    }

    #[test]
    fn the_progress_reward_is_the_distance_closed_on_each_target_and_nothing_across_a_hit() {
        let sim = SimConfig::default();
        let mut rng = streams::rng(5, 0);
        let targets = generate_with(&mut rng, 50, TargetArea::default());
        let steps = 3_000;
        // The seed's heuristic hits a few targets in 30 s: the sum crosses hits.
        let mut pilot = policy::Heuristic::default();
        let rewards = NeuroRewards {
            hit: 0.0,
            distance_per_m_s: 0.0,
            out_of_bounds_per_s: 0.0,
            early_stop_below: f64::NEG_INFINITY,
            progress_per_m: 1.0,
        };
        let flight = FitnessFlight {
            targets: targets.clone(),
            delay_steps: 0,
            look_ahead: 0,
            world: FlightWorld::AsConfigured,
        };
        let scored = policy_fitness(&mut pilot, &sim, &flight, steps, &rewards);
        assert!(scored.hits >= 2, "{scored:?}");

        // Independently: per chased target, its distance at the first step chasing it minus
        // the distance at its last (the hit), plus the open segment at the end.
        pilot.reset();
        let mut replay = Flight::new(&sim, &targets, 0);
        let mut expected = 0.0;
        let mut segment_start: Option<f64> = None;
        let mut last_m = 0.0;
        for _ in 0..steps {
            let step = replay.step(|observation| pilot.act(observation));
            let state = replay.state();
            let d = (step.target.x_m - state.x_m).hypot(step.target.y_m - state.y_m);
            let start = *segment_start.get_or_insert(d);
            last_m = d;
            if step.hit {
                expected += start - d;
                segment_start = None;
            }
        }
        if let Some(start) = segment_start {
            expected += start - last_m;
        }
        assert_eq!(replay.hits(), scored.hits);
        assert!(
            (scored.reward - expected).abs() < 1e-9,
            "{} vs {expected}",
            scored.reward
        );
        assert!(expected > 0.5, "the heuristic closes distance: {expected}");

        // Off by default, and then not written.
        let default = serde_json::to_value(NeuroRewards::default()).unwrap();
        assert!(default.get("progress_per_m").is_none(), "{default}");
    }
}
