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

/// How long one policy decision takes, over a benchmark flight: what a real-time autopilot
/// must fit in its 10 ms step.
#[derive(Debug, Clone, Serialize)]
pub struct DecisionTimes {
    pub decisions: u64,
    pub hits: usize,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// The step period of the model, us (10,000 at the seed's dt).
    pub budget_us: f64,
}

/// Times every `policy.act` of the benchmark flight through `targets` (the model step, hit
/// test and bounds are outside the timing).
pub fn time_decisions(
    policy: &mut dyn Policy,
    sim: &SimConfig,
    targets: &[vehicle_sim::Target],
    settings: &crate::EvalSettings,
) -> DecisionTimes {
    let steps = crate::eval::step_count(settings.duration_secs, sim.model.dt_secs);
    policy.reset();
    let mut flight = Flight::new(sim, targets, 0).with_look_ahead(settings.look_ahead);
    let mut times_us = Vec::with_capacity(steps as usize);
    for _ in 0..steps {
        flight.step(|observation| {
            let start = Instant::now();
            let thrusts = policy.act(observation);
            times_us.push(start.elapsed().as_secs_f64() * 1e6);
            thrusts
        });
    }
    let mean_us = times_us.iter().sum::<f64>() / times_us.len().max(1) as f64;
    times_us.sort_by(f64::total_cmp);
    let at = |q: f64| {
        times_us
            .get(((times_us.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    DecisionTimes {
        decisions: steps,
        hits: flight.hits(),
        mean_us,
        p50_us: at(0.5),
        p99_us: at(0.99),
        max_us: at(1.0),
        budget_us: sim.model.dt_secs * 1e6,
    }
}
