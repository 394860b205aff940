//! Raw speed of the flight model and of a policy on it, single-threaded.

use std::hint::black_box;
use std::time::{Duration, Instant};

use policy::neural::Activation;
use policy::{
    Feature, Heuristic, Mlp, MlpPolicy, MlpTopology, Network, NeuralPolicy, OutputActivation,
    Policy, Topology,
};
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

impl std::fmt::Display for BenchResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:<26} {:>8.2} M steps/s  ({} steps in {:.3} s, one core)",
            self.what,
            self.steps_per_sec / 1e6,
            self.steps,
            self.wall_secs
        )
    }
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
    // The distilled networks' shapes (`Mlp`, input-major), what their fine-tuning flies: two
    // hidden layers (`distilled-current.json`'s depth) and three (`distilled.json`).
    let with_mlp = measure("model+mlp(10-64-64-2)", steps / 20, |n| {
        chase(&mut distilled_shape(&[64, 64]), sim, &targets, n);
    });
    let with_deeper_mlp = measure("model+mlp(10-64-64-64-2)", steps / 20, |n| {
        chase(&mut distilled_shape(&[64, 64, 64]), sim, &targets, n);
    });
    vec![
        model_only,
        with_heuristic,
        with_neural,
        with_mlp,
        with_deeper_mlp,
    ]
}

/// A tanh MLP with these hidden widths reading the look-ahead distilled network's features,
/// with fixed parameters of the size training gives.
fn distilled_shape(hidden: &[usize]) -> MlpPolicy {
    let layers = std::iter::once(10)
        .chain(hidden.iter().copied())
        .chain(std::iter::once(2))
        .collect();
    let topology = MlpTopology {
        layers,
        hidden_activation: Activation::Tanh,
    };
    let parameters = (0..topology.parameter_count())
        .map(|i| ((i * 7919) % 200) as f32 / 400.0 - 0.25)
        .collect();
    let mlp = Mlp::new(topology, OutputActivation::Clip, parameters).expect("finite parameters");
    let features = [
        Feature::DxM,
        Feature::DyM,
        Feature::NextDxM,
        Feature::NextDyM,
        Feature::VelocityXMps,
        Feature::VelocityYMps,
        Feature::PitchRad,
        Feature::PitchVelocityRadps,
        Feature::XM,
        Feature::YM,
    ];
    MlpPolicy::new(mlp, features.to_vec()).expect("one feature per input")
}

/// How long one policy decision takes, over a benchmark flight: what a real-time autopilot
/// must fit in its 10 ms step. Wall time is what the step sees; the thread's CPU time is the
/// decision's compute, which other processes on the machine leave alone (policies are
/// single-threaded), so it is the figure a loaded machine can still check.
#[derive(Debug, Clone, Serialize)]
pub struct DecisionTimes {
    pub decisions: u64,
    pub hits: usize,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// The same figures in the deciding thread's CPU time (on a platform without a thread
    /// CPU clock, not unix, the wall time again).
    pub cpu_mean_us: f64,
    pub cpu_p50_us: f64,
    pub cpu_p99_us: f64,
    pub cpu_max_us: f64,
    /// The step period of the model, us (10,000 at the seed's dt).
    pub budget_us: f64,
}

/// `N decisions, H hits; per decision mean ...`: wall time then thread CPU time, in us.
impl std::fmt::Display for DecisionTimes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} decisions, {} hits; per decision mean {:.0} us, p50 {:.0} us, p99 {:.0} us, max {:.0} us of a {:.0} us step (one core); in the thread's CPU time mean {:.0} us, p50 {:.0} us, p99 {:.0} us, max {:.0} us",
            self.decisions,
            self.hits,
            self.mean_us,
            self.p50_us,
            self.p99_us,
            self.max_us,
            self.budget_us,
            self.cpu_mean_us,
            self.cpu_p50_us,
            self.cpu_p99_us,
            self.cpu_max_us,
        )
    }
}

/// CPU time the calling thread has used so far.
#[cfg(unix)]
fn thread_cpu_time() -> Option<Duration> {
    let now = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    Some(Duration::new(
        u64::try_from(now.tv_sec).ok()?,
        u32::try_from(now.tv_nsec).ok()?,
    ))
}

#[cfg(not(unix))]
fn thread_cpu_time() -> Option<Duration> {
    None
}

/// Mean, p50, p99 and max of `times_us` (sorted in place).
fn summary(times_us: &mut [f64]) -> [f64; 4] {
    let mean_us = times_us.iter().sum::<f64>() / times_us.len().max(1) as f64;
    times_us.sort_by(f64::total_cmp);
    let at = |q: f64| {
        times_us
            .get(((times_us.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    [mean_us, at(0.5), at(0.99), at(1.0)]
}

/// Times every `policy.act` of the benchmark flight through `targets` (the model step, hit
/// test and bounds are outside the timing), in wall and in thread CPU time.
pub fn time_decisions(
    policy: &mut dyn Policy,
    sim: &SimConfig,
    targets: &[vehicle_sim::Target],
    settings: &crate::EvalSettings,
) -> DecisionTimes {
    let steps = crate::eval::step_count(settings.duration_secs, sim.model.dt_secs);
    policy.reset();
    let mut flight = Flight::new(sim, targets, 0).with_look_ahead(settings.look_ahead);
    let mut wall_us = Vec::with_capacity(steps as usize);
    let mut cpu_us = Vec::with_capacity(steps as usize);
    for _ in 0..steps {
        flight.step(|observation| {
            let cpu_start = thread_cpu_time();
            let start = Instant::now();
            let thrusts = policy.act(observation);
            let wall = start.elapsed();
            let cpu = cpu_start
                .zip(thread_cpu_time())
                .map_or(wall, |(before, after)| after.saturating_sub(before));
            wall_us.push(wall.as_secs_f64() * 1e6);
            cpu_us.push(cpu.as_secs_f64() * 1e6);
            thrusts
        });
    }
    let [mean_us, p50_us, p99_us, max_us] = summary(&mut wall_us);
    let [cpu_mean_us, cpu_p50_us, cpu_p99_us, cpu_max_us] = summary(&mut cpu_us);
    DecisionTimes {
        decisions: steps,
        hits: flight.hits(),
        mean_us,
        p50_us,
        p99_us,
        max_us,
        cpu_mean_us,
        cpu_p50_us,
        cpu_p99_us,
        cpu_max_us,
        budget_us: sim.model.dt_secs * 1e6,
    }
}

// The test reads the thread CPU clock, which only unix has here.
#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use policy::Observation;

    /// Waits 1 ms per decision without computing.
    #[derive(Debug)]
    struct Sleeper;

    impl Policy for Sleeper {
        fn name(&self) -> &str {
            "sleeper"
        }
        fn reset(&mut self) {}
        fn act(&mut self, _observation: &Observation) -> Thrusts {
            std::thread::sleep(Duration::from_millis(1));
            Thrusts::new(0.5, 0.5)
        }
    }

    #[test]
    fn decisions_are_timed_in_wall_and_in_cpu_time_apart() {
        let sim = SimConfig::default();
        let targets = generate(1, 10, TargetArea::default());
        let settings = crate::EvalSettings {
            duration_secs: 0.2,
            ..crate::EvalSettings::default()
        };
        let times = time_decisions(&mut Sleeper, &sim, &targets, &settings);
        assert_eq!(times.decisions, 20);
        assert!(
            times.p50_us >= 1000.0 && times.max_us >= times.p99_us,
            "{times:?}"
        );
        // A sleep costs the thread microseconds of CPU, not the millisecond it waits.
        assert!(times.cpu_p50_us < 500.0, "{times:?}");
        assert!(times.cpu_max_us >= times.cpu_p99_us, "{times:?}");
    }
}
