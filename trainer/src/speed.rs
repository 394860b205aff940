//! Raw speed of the flight model and of a policy on it, single-threaded.

use std::hint::black_box;
use std::time::{Duration, Instant};

use policy::batch::BatchScratch;
use policy::neural::Activation;
use policy::{
    BatchPolicy, Feature, Heuristic, Mlp, MlpBatch, MlpPolicy, MlpTopology, Network, NeuralBatch,
    NeuralPolicy, OutputActivation, Policy, Topology,
};
use serde::Serialize;
use vehicle_sim::targets::{TargetArea, generate};
use vehicle_sim::{SimConfig, State, Thrusts, step};

use crate::flight::{Flight, FlightWorld, Flights};
use crate::neuro::calm::calm_fitness;
use crate::neuro::{FitnessFlight, NeuroRewards};

/// Steps per second measured for one configuration (for a forward pass alone, a step is one
/// state's pass; for the peak row, one multiply-add).
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    pub what: String,
    /// States per batched pass (lockstep flights), when batched.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub batch: Option<usize>,
    pub steps: u64,
    pub wall_secs: f64,
    pub steps_per_sec: f64,
    /// The network's multiply-adds per second, when a network flies.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub multiply_adds_per_sec: Option<f64>,
    /// `multiply_adds_per_sec` over the peak row's, measured in the same run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub of_peak: Option<f64>,
}

impl std::fmt::Display for BenchResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.batch {
            Some(batch) => format!("{} B={batch}", self.what),
            None => self.what.clone(),
        };
        write!(
            f,
            "{:<40} {:>8.2} M steps/s  ({} steps in {:.3} s, one core)",
            what,
            self.steps_per_sec / 1e6,
            self.steps,
            self.wall_secs
        )?;
        if let Some(rate) = self.multiply_adds_per_sec {
            write!(f, "  {:.2} G mul-add/s", rate / 1e9)?;
        }
        if let Some(of_peak) = self.of_peak {
            write!(f, " ({:.0}% of peak)", 100.0 * of_peak)?;
        }
        Ok(())
    }
}

fn measure(what: &str, steps: u64, run: impl FnOnce(u64)) -> BenchResult {
    let start = Instant::now();
    run(steps);
    let wall_secs = start.elapsed().as_secs_f64();
    BenchResult {
        what: what.to_owned(),
        batch: None,
        steps,
        wall_secs,
        steps_per_sec: steps as f64 / wall_secs,
        multiply_adds_per_sec: None,
        of_peak: None,
    }
}

impl BenchResult {
    /// The same row with the network's multiply-adds per step and the batch size.
    fn with_network(mut self, multiply_adds_per_step: u64, batch: Option<usize>) -> Self {
        self.multiply_adds_per_sec = Some(self.steps_per_sec * multiply_adds_per_step as f64);
        self.batch = batch;
        self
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
    let network = report_shape();
    let report_macs = multiply_adds(&[8, 64, 2]);
    let with_neural = measure("model+neural(8-64-2)", steps / 10, |n| {
        chase(&mut NeuralPolicy::new(network.clone()), sim, &targets, n);
    })
    .with_network(report_macs, None);
    // The distilled networks' shapes (`Mlp`, input-major), what their fine-tuning flies: two
    // hidden layers (`distilled-current.json`'s depth) and three (`distilled.json`).
    let with_mlp = measure("model+mlp(10-64-64-2)", steps / 20, |n| {
        chase(&mut distilled_shape(&[64, 64]), sim, &targets, n);
    })
    .with_network(multiply_adds(&[10, 64, 64, 2]), None);
    let with_deeper_mlp = measure("model+mlp(10-64-64-64-2)", steps / 20, |n| {
        chase(&mut distilled_shape(&[64, 64, 64]), sim, &targets, n);
    })
    .with_network(multiply_adds(&[10, 64, 64, 64, 2]), None);
    let mut rows = vec![
        model_only,
        with_heuristic,
        with_neural,
        with_mlp,
        with_deeper_mlp,
    ];
    rows.extend(bench_batched(sim, &targets, steps));
    rows
}

/// Multiply-adds of one pass through layers of these widths.
fn multiply_adds(layers: &[usize]) -> u64 {
    layers.windows(2).map(|w| (w[0] * w[1]) as u64).sum()
}

/// The report's 8-64-2 with `neural.json`'s relu hidden units (the report's sigmoid ones cost
/// about twice as much a pass) and fixed parameters of the size training gives.
fn report_shape() -> Network {
    let topology = Topology {
        hidden_activation: policy::neural::Activation::Relu,
        ..Topology::REPORT
    };
    Network::new(
        topology,
        (0..topology.parameter_count())
            .map(|i| ((i * 7919) % 200) as f32 / 400.0 - 0.25)
            .collect(),
    )
    .expect("finite parameters")
}

/// The batch sizes of the batched rows.
pub const BATCH_SIZES: [usize; 4] = [1, 8, 64, 256];

/// The multiply-add peak of this core for the batched passes' code, then each shipped
/// network shape's batched pass alone at every [`BATCH_SIZES`] (states per second, and its
/// multiply-adds against the peak), then the model flying lockstep flights with each.
fn bench_batched(sim: &SimConfig, targets: &[vehicle_sim::Target], steps: u64) -> Vec<BenchResult> {
    let mut rows = Vec::new();
    let mut peak = measure("mul+add peak (f32, 12 chains)", steps * 400, |n| {
        let rounds = n / (12 * policy::batch::LANES as u64);
        black_box(policy::batch::multiply_add_peak(rounds));
    });
    peak.multiply_adds_per_sec = Some(peak.steps_per_sec);
    let peak_rate = peak.steps_per_sec;
    rows.push(peak);
    let against_peak = |mut row: BenchResult| {
        row.of_peak = row.multiply_adds_per_sec.map(|rate| rate / peak_rate);
        row
    };
    let network = report_shape();
    let shallow = distilled_shape(&[64, 64]);
    let deep = distilled_shape(&[64, 64, 64]);
    let shapes: [(&str, &[usize]); 3] = [
        ("neural(8-64-2) pass", &[8, 64, 2]),
        ("mlp(10-64-64-2) pass", &[10, 64, 64, 2]),
        ("mlp(10-64-64-64-2) pass", &[10, 64, 64, 64, 2]),
    ];
    for (what, layers) in shapes {
        let macs = multiply_adds(layers);
        for batch in BATCH_SIZES {
            let groups = policy::batch::groups_for(batch);
            let inputs = vec![[0.1f32; policy::batch::LANES]; groups * layers[0]];
            let mut outputs = vec![[[0.0f32; policy::batch::LANES]; 2]; groups];
            let mut scratch = BatchScratch::default();
            // About the same work per row: passes of `batch` states.
            let states = (steps * 2 / macs.max(1) * 10).max(batch as u64);
            let row = measure(what, states / batch as u64 * batch as u64, |n| {
                for _ in 0..n / batch as u64 {
                    match layers.len() {
                        3 => network.forward_batch(black_box(&inputs), &mut outputs, &mut scratch),
                        4 => shallow.mlp().forward_batch(
                            black_box(&inputs),
                            &mut outputs,
                            &mut scratch,
                        ),
                        _ => {
                            deep.mlp()
                                .forward_batch(black_box(&inputs), &mut outputs, &mut scratch)
                        }
                    }
                    black_box(&outputs);
                }
            });
            rows.push(against_peak(row.with_network(macs, Some(batch))));
        }
    }
    // An ES generation's calm fitness flights (`neuro::calm`): eight networks, one a lane.
    let row = measure("model+neural(8-64-2) ES lanes", steps / 10, |n| {
        fly_es_lanes(&network, sim, targets, n);
    });
    rows.push(against_peak(row.with_network(
        multiply_adds(&[8, 64, 2]),
        Some(policy::batch::LANES),
    )));
    // The model, hit test and policy together: lockstep flights of one network.
    for batch in [8, 64] {
        let row = measure("model+neural(8-64-2) lockstep", steps / 10, |n| {
            chase_lockstep(&mut NeuralBatch::shared(&network, batch), sim, targets, n);
        });
        rows.push(against_peak(
            row.with_network(multiply_adds(&[8, 64, 2]), Some(batch)),
        ));
        let row = measure("model+mlp(10-64-64-64-2) lockstep", steps / 20, |n| {
            chase_lockstep(&mut MlpBatch::new(&deep, batch), sim, targets, n);
        });
        rows.push(against_peak(
            row.with_network(multiply_adds(&[10, 64, 64, 64, 2]), Some(batch)),
        ));
    }
    rows
}

/// [`chase`] for a batch: `policy.lanes()` flights in lockstep, `n` steps in all (each lane
/// starting at its own target), a flight off screen restarting from the start.
fn chase_lockstep<P: BatchPolicy>(
    policy: &mut P,
    sim: &SimConfig,
    targets: &[vehicle_sim::Target],
    n: u64,
) {
    let lanes = policy.lanes();
    let per_lane = targets.len() / lanes;
    let mut flights = Flights::new(
        (0..lanes)
            .map(|lane| Flight::new(sim, &targets[lane * per_lane..(lane + 1) * per_lane], 0))
            .collect(),
    );
    let mut off_screen = Vec::new();
    for _ in 0..n / lanes as u64 {
        flights.step(policy, |lane, _, step| {
            if !step.in_bounds {
                off_screen.push(lane);
            }
        });
        for lane in off_screen.drain(..) {
            flights.restart_from_start(lane);
        }
    }
    black_box((flights.flight(0).state(), flights.flight(lanes - 1).hits()));
}

/// At least `n` steps of eight networks near `network` (one a lane) flying fitness flights in
/// still air side by side ([`crate::neuro::calm`]), each lane from its own target; a flight
/// that leaves the screen ends there (charged past the early stop at once), and the group
/// flies again until the steps are flown. Stopped lanes still ride in the pass, as in
/// training; only the steps flown count.
fn fly_es_lanes(network: &Network, sim: &SimConfig, targets: &[vehicle_sim::Target], n: u64) {
    let lanes = policy::batch::LANES;
    let networks: Vec<Network> = (0..lanes)
        .map(|lane| {
            let nudged = network
                .parameters()
                .iter()
                .enumerate()
                .map(|(i, p)| p + ((i * 31 + lane * 17) % 13) as f32 * 1e-3);
            Network::new(network.topology(), nudged.collect()).expect("finite parameters")
        })
        .collect();
    let network_refs: Vec<&Network> = networks.iter().collect();
    let group = policy::batch::NetworkLanes::new(&network_refs);
    let per_lane = targets.len() / lanes;
    let flights: Vec<FitnessFlight> = (0..lanes)
        .map(|lane| FitnessFlight {
            targets: targets[lane * per_lane..(lane + 1) * per_lane].to_vec(),
            delay_steps: 0,
            look_ahead: 0,
            world: FlightWorld::AsConfigured,
        })
        .collect();
    let flight_refs: Vec<&FitnessFlight> = flights.iter().collect();
    let rewards = NeuroRewards {
        hit: 30.0,
        distance_per_m_s: 0.0,
        out_of_bounds_per_s: 1e6,
        early_stop_below: 0.0,
        progress_per_m: 0.0,
    };
    let mut flown = 0;
    while flown < n {
        let budget = (n - flown).div_ceil(lanes as u64);
        let fitness = calm_fitness(&group, sim, &flight_refs, budget, &rewards);
        flown += fitness.iter().map(|f| f.steps).sum::<u64>();
        black_box(&fitness);
    }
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
