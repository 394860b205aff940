//! Fitness flights: a network flies training targets (on states up to a few steps old if
//! asked) and is scored by its rewards.

use policy::{Network, NeuralPolicy, Policy};
use vehicle_sim::SimConfig;
use vehicle_sim::targets::Target;

use super::config::NeuroRewards;
use crate::flight::Flight;

/// Cumulative reward of one flight and the steps it took (it may end early).
#[derive(Debug, Clone, Copy)]
pub struct Fitness {
    pub reward: f64,
    pub hits: usize,
    pub steps: u64,
}

/// One fitness flight: its targets, how old the states the network sees are, and how many
/// upcoming targets it is shown (0 for the report's network).
#[derive(Debug, Clone)]
pub struct FitnessFlight {
    pub targets: Vec<Target>,
    pub delay_steps: usize,
    pub look_ahead: usize,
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
    let mut flight =
        Flight::new(sim, &flight.targets, flight.delay_steps).with_look_ahead(flight.look_ahead);
    let dt = sim.model.dt_secs;
    let distance_weight = rewards.distance_per_m_s * dt;
    let out_of_bounds_weight = rewards.out_of_bounds_per_s * dt;
    let mut reward = 0.0;
    let mut flown = 0;
    // The distance to the chased target before the step (none just after a hit).
    let mut before_m: Option<f64> = None;
    while flown < steps {
        let step = flight.step(|observation| policy.act(observation));
        let state = flight.state();
        flown += 1;
        if step.hit {
            reward += rewards.hit;
        }
        let (dx, dy) = (step.target.x_m - state.x_m, step.target.y_m - state.y_m);
        let distance_m = (dx * dx + dy * dy).sqrt();
        // Subtracted term by term: the order of these sums is part of the shipped results.
        reward -= distance_weight * distance_m;
        if rewards.progress_per_m != 0.0 {
            if let Some(before_m) = before_m {
                reward += rewards.progress_per_m * (before_m - distance_m);
            }
            before_m = (!step.hit).then_some(distance_m);
        }
        if !step.in_bounds {
            reward -= out_of_bounds_weight;
        }
        if !state.is_finite() {
            reward = f64::NEG_INFINITY;
            break;
        }
        if reward < rewards.early_stop_below {
            let last_step = -distance_weight * distance_m
                - if step.in_bounds {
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
        hits: flight.hits(),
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
    flights.iter().fold(
        Fitness {
            reward: 0.0,
            hits: 0,
            steps: 0,
        },
        |total, flight| {
            let f = policy_fitness(policy, sim, flight, steps, rewards);
            Fitness {
                reward: total.reward + f.reward,
                hits: total.hits + f.hits,
                steps: total.steps + f.steps,
            }
        },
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
