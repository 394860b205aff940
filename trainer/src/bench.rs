//! Raw speed of the flight model and of a policy on it, single-threaded.

use std::hint::black_box;
use std::time::Instant;

use policy::{Heuristic, Network, NeuralPolicy, Policy, Topology};
use serde::Serialize;
use vehicle_sim::targets::{TargetArea, generate};
use vehicle_sim::{SimConfig, State, Thrusts, step};

use crate::flight::Flight;

/// Steps per second measured for one configuration.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    pub what: &'static str,
    pub steps: u64,
    pub wall_secs: f64,
    pub steps_per_sec: f64,
}

fn measure(what: &'static str, steps: u64, run: impl FnOnce(u64)) -> BenchResult {
    let start = Instant::now();
    run(steps);
    let wall_secs = start.elapsed().as_secs_f64();
    BenchResult {
        what,
        steps,
        wall_secs,
        steps_per_sec: steps as f64 / wall_secs,
    }
}

/// `n` steps of `policy` chasing `targets`, as in the benchmark. A flight that leaves the
/// screen restarts from the start state, so the figure never measures a diverged flight.
fn chase<P: Policy>(policy: &mut P, sim: &SimConfig, targets: &[vehicle_sim::Target], n: u64) {
    let mut flight = Flight::new(sim, targets, 0);
    for _ in 0..n {
        if !flight.step(|observation| policy.act(observation)).in_bounds {
            flight.restart_from_start();
        }
    }
    black_box((flight.state(), flight.hits()));
}

/// Model alone under a bang-bang pitch-levelling command (keeps the pitch in the range flights
/// see), then model + heuristic chasing a generated target set with the hit test, as in the
/// benchmark.
pub fn bench_sim(sim: &SimConfig, steps: u64) -> Vec<BenchResult> {
    let model_only = measure("model", steps, |n| {
        let mut state = State::START;
        for _ in 0..n {
            state = step(
                &sim.model,
                black_box(&state),
                black_box(Thrusts::new(0.51, 0.5)),
            );
        }
        black_box(state);
    });
    let targets = generate(0, 100_000, TargetArea::default());
    let with_heuristic = measure("model+heuristic+hit-test", steps, |n| {
        chase(&mut Heuristic::default(), sim, &targets, n);
    });
    let network = Network::new(
        Topology::REPORT,
        (0..Topology::REPORT.parameter_count())
            .map(|i| ((i * 7919) % 200) as f32 / 400.0 - 0.25)
            .collect(),
    )
    .expect("finite parameters");
    let with_neural = measure("model+neural(8-64-2)", steps / 10, |n| {
        chase(&mut NeuralPolicy::new(network.clone()), sim, &targets, n);
    });
    vec![model_only, with_heuristic, with_neural]
}
