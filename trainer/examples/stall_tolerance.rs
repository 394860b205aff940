//! How much control delay the shipped policies survive, offline: the numbers behind the
//! real-time speeds the end-to-end tests use.
//!
//! Flies a 40-waypoint box (the corners of tests/tests/swap.rs) with each policy under
//! (a) a constant delay: every command computed on the state `delay` steps old, and
//! (b) stalls: every 4 s, `gap` steps flown on the last command (a process not scheduled),
//! at 134 phases of the stall, and counts flights that do not finish the box in 300 s.
//!
//! Run: `cargo run --release -p trainer --example stall_tolerance [-- POLICY.json ...]`
//! (default: the shipped Q-table, network and distilled network).

use policy::{Policy, PolicySource};
use trainer::Flight;
use vehicle_sim::{SimConfig, Target, Thrusts};

const MAX_STEPS: usize = 30_000;
const STALL_EVERY_STEPS: usize = 400;

/// Whether the box is finished when commands come from `delay` steps back and, every
/// `STALL_EVERY_STEPS` (shifted by `phase`), `gap` steps fly on the held command.
fn finishes(
    policy: &mut dyn Policy,
    targets: &[Target],
    delay: usize,
    gap: usize,
    phase: usize,
) -> bool {
    let sim = SimConfig::default();
    policy.reset();
    let mut flight = Flight::new(&sim, targets, delay);
    let mut held = Thrusts::HALF;
    for index in 0..MAX_STEPS {
        let stalled = (index + phase) % STALL_EVERY_STEPS < gap;
        flight.step(|observation| {
            if !stalled {
                held = policy.act(observation);
            }
            held
        });
        if flight.is_exhausted() {
            return true;
        }
    }
    false
}

fn main() -> anyhow::Result<()> {
    let corners = [(0.4, 0.25), (-0.4, 0.25), (-0.4, -0.25), (0.4, -0.25)];
    let targets: Vec<Target> = (0..40)
        .map(|i| Target {
            x_m: corners[i % 4].0,
            y_m: corners[i % 4].1,
        })
        .collect();
    let phases: Vec<usize> = (0..STALL_EVERY_STEPS).step_by(3).collect();
    let mut paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        paths = ["qtable", "neural", "distilled"]
            .map(|name| format!("policies/{name}.json"))
            .to_vec();
    }
    for name in &paths {
        let source = PolicySource::File(name.into());
        let mut policy = policy::load(&source, Default::default())?;
        for delay in [0, 2, 4, 8, 15, 30] {
            let ok = finishes(policy.as_mut(), &targets, delay, 0, 0);
            println!(
                "{name}: constant delay {delay:>3} steps: {}",
                if ok { "finishes" } else { "does not finish" }
            );
        }
        for gap in [10, 25, 50, 100] {
            let failed = phases
                .iter()
                .filter(|&&phase| !finishes(policy.as_mut(), &targets, 0, gap, phase))
                .count();
            println!(
                "{name}: stalls of {gap:>3} steps every 4 s: {failed}/{} flights do not finish",
                phases.len()
            );
        }
    }
    Ok(())
}
