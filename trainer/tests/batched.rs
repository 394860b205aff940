//! Every shipped network flown in lockstep, batched, gives each flight the commands it gets
//! flown alone, bit for bit, with flights ending at different steps.
#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::path::PathBuf;

use policy::{Policy, PolicyFile};
use trainer::{Flight, Flights};
use vehicle_sim::SimConfig;
use vehicle_sim::targets::{Target, TargetArea, generate};

fn shipped(name: &str) -> PolicyFile {
    // The manifest's folder when the test runs: a binary reused from another clone reads this one.
    let path = PathBuf::from(
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
    )
    .join("../policies")
    .join(name);
    policy::load_file(&path).unwrap()
}

/// Each step's thrusts (as bits) and the hits, flown alone for `steps`.
fn alone(
    policy: &mut dyn Policy,
    sim: &SimConfig,
    targets: &[Target],
    steps: usize,
) -> (Vec<[u64; 2]>, usize) {
    policy.reset();
    let mut flight = Flight::new(sim, targets, 0).with_look_ahead(policy::MAX_LOOK_AHEAD);
    let commands = (0..steps)
        .map(|_| {
            let step = flight.step(|observation| policy.act(observation));
            [step.thrusts.left.to_bits(), step.thrusts.right.to_bits()]
        })
        .collect();
    (commands, flight.hits())
}

#[test]
fn shipped_networks_fly_each_lockstep_flight_as_alone() {
    let sim = SimConfig::default();
    // Sets 101-103 and more: 11 flights, a full group of eight and three in the next.
    let sets: Vec<Vec<Target>> = (101..112)
        .map(|seed| generate(seed, 200, TargetArea::default()))
        .collect();
    let full_steps = 4_000;
    // Lane l stops after `full_steps - 300 l` steps: a ragged batch.
    let length = |lane: usize| full_steps - 300 * lane;
    for name in [
        "neural.json",
        "distilled.json",
        "distilled-current.json",
        "ppo.json",
        "qtable.json",
    ] {
        let file = shipped(name);
        let mut batch = file.to_batch_policy(sets.len()).unwrap();
        let mut flights = Flights::new(
            sets.iter()
                .map(|set| Flight::new(&sim, set, 0).with_look_ahead(policy::MAX_LOOK_AHEAD))
                .collect(),
        );
        let mut commands = vec![Vec::new(); sets.len()];
        let mut flown = vec![0; sets.len()];
        batch.reset();
        while flights.any_flying() {
            flights.step(batch.as_mut(), |lane, _, step| {
                commands[lane].push([step.thrusts.left.to_bits(), step.thrusts.right.to_bits()]);
                flown[lane] += 1;
            });
            for (lane, &steps) in flown.iter().enumerate() {
                if flights.is_flying(lane) && steps == length(lane) {
                    flights.stop(lane);
                }
            }
        }
        let mut single = file.to_policy().unwrap();
        for (lane, set) in sets.iter().enumerate() {
            let (expected, hits) = alone(single.as_mut(), &sim, set, length(lane));
            assert!(
                commands[lane] == expected,
                "{name}, lane {lane}: the commands differ"
            );
            assert_eq!(flights.flight(lane).hits(), hits, "{name}, lane {lane}");
        }
    }
}

/// `trainer eval` over several sets: every shipped policy's report for each set, flown in
/// lockstep with the others (batched for the networks), is the report of that set alone, in
/// still air and in `storm` (the estimator in every lane).
#[test]
fn several_sets_in_lockstep_report_what_each_reports_alone() {
    use trainer::eval::{EvalSettings, fly, fly_sets};
    let sets: Vec<Vec<Target>> = (101..110)
        .map(|seed| generate(seed, 200, TargetArea::default()))
        .collect();
    let sets: Vec<&[Target]> = sets.iter().map(Vec::as_slice).collect();
    let settings = EvalSettings {
        duration_secs: 20.0,
        ..EvalSettings::default()
    };
    for world in ["calm", "storm"] {
        let sim = SimConfig {
            disturbances: vehicle_sim::Disturbances::preset(world).unwrap(),
            ..SimConfig::default()
        };
        for name in [
            "neural.json",
            "distilled.json",
            "distilled-wind.json",
            "ppo.json",
            "qtable.json",
        ] {
            let mut policy = shipped(name).to_policy().unwrap();
            let together = fly_sets(policy.as_mut(), &sim, &sets, &settings);
            for (lane, set) in sets.iter().enumerate() {
                let report = fly(policy.as_mut(), &sim, set, &settings);
                assert!(together[lane] == report, "{name} in {world}, set {lane}");
            }
        }
    }
}
