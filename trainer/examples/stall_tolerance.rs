//! How much control delay the shipped policies survive, offline: the numbers behind the
//! real-time speeds the end-to-end tests use.
//!
//! Flies a 40-waypoint box (the corners of tests/tests/swap.rs) with each policy under
//! (a) a constant delay: every command computed on the state `delay` steps old, and
//! (b) stalls: every 4 s, `gap` steps flown on the last command (a process not scheduled),
//! at 134 phases of the stall, and counts flights that do not finish the box in 300 s.
//!
//! Run: `cargo run --release -p trainer --example stall_tolerance [-- [--phase-step N]
//! POLICY.json ...]` (default: the shipped Q-table, network and distilled network; every 3rd
//! step of the 4 s as a phase, 134 of them; the experts plan thousands of rollouts a step, so
//! measure them with a coarser `--phase-step`, 27: 15 phases). The phases fly in parallel.
//! `--disturbances PRESET|FILE [--disturbance-seed N]` flies every flight in that world (with
//! noisy sensors through the estimator, as `trainer eval` does).

use clap::Parser;
use policy::{Policy, PolicySource};
use rayon::prelude::*;
use trainer::Flight;
use vehicle_sim::{SimConfig, Target, Thrusts};

const MAX_STEPS: usize = 30_000;
const STALL_EVERY_STEPS: usize = 400;

/// How a flight of the box went.
struct Outcome {
    finished: bool,
    hits: usize,
    off_screen_secs: f64,
}

/// Flies the box with commands from `delay` steps back and, every `STALL_EVERY_STEPS`
/// (shifted by `phase`), `gap` steps on the held command; until it is finished or 300 s.
fn fly(
    policy: &mut dyn Policy,
    sim: &SimConfig,
    targets: &[Target],
    delay: usize,
    gap: usize,
    phase: usize,
) -> Outcome {
    policy.reset();
    let mut flight = Flight::new(sim, targets, delay);
    let mut held = Thrusts::HALF;
    let mut off_screen_steps = 0u32;
    for index in 0..MAX_STEPS {
        let stalled = (index + phase) % STALL_EVERY_STEPS < gap;
        let step = flight.step(|observation| {
            if !stalled {
                held = policy.act(observation);
            }
            held
        });
        off_screen_steps += u32::from(!step.in_bounds);
        if flight.is_exhausted() {
            break;
        }
    }
    Outcome {
        finished: flight.is_exhausted(),
        hits: flight.hits(),
        off_screen_secs: f64::from(off_screen_steps) * sim.model.dt_secs,
    }
}

#[derive(Parser)]
struct Args {
    /// Steps between the stall phases tried (within the 400 steps between stalls).
    #[arg(long, default_value_t = 3)]
    phase_step: usize,
    /// Only the constant delays, no stalls.
    #[arg(long)]
    delays_only: bool,
    /// A disturbances preset or file (docs/disturbances.md); default calm.
    #[arg(long)]
    disturbances: Option<String>,
    /// Seed of the disturbances' draws (default: the table's).
    #[arg(long)]
    disturbance_seed: Option<u64>,
    /// Policy files (default: the shipped Q-table, network and distilled network).
    paths: Vec<String>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    anyhow::ensure!(
        (1..STALL_EVERY_STEPS).contains(&args.phase_step),
        "--phase-step {}: must be 1-{}",
        args.phase_step,
        STALL_EVERY_STEPS - 1
    );
    let mut sim = SimConfig::default();
    if let Some(arg) = &args.disturbances {
        sim.disturbances = vehicle_sim::Disturbances::from_arg(arg)?;
    }
    if let Some(seed) = args.disturbance_seed {
        sim.disturbances.seed = seed;
    }
    let sim = &sim;
    let corners = [(0.4, 0.25), (-0.4, 0.25), (-0.4, -0.25), (0.4, -0.25)];
    let targets: Vec<Target> = (0..40)
        .map(|i| Target {
            x_m: corners[i % 4].0,
            y_m: corners[i % 4].1,
        })
        .collect();
    let phases: Vec<usize> = (0..STALL_EVERY_STEPS).step_by(args.phase_step).collect();
    let mut paths = args.paths;
    if paths.is_empty() {
        paths = ["qtable", "neural", "distilled"]
            .map(|name| format!("policies/{name}.json"))
            .to_vec();
    }
    for name in &paths {
        let source = PolicySource::File(name.into());
        let load = || policy::load(&source, Default::default());
        let mut policy = load()?;
        for delay in [0, 2, 4, 6, 8, 15, 30] {
            let outcome = fly(policy.as_mut(), sim, &targets, delay, 0, 0);
            if outcome.finished {
                println!("{name}: constant delay {delay:>3} steps: finishes");
            } else {
                println!(
                    "{name}: constant delay {delay:>3} steps: does not finish ({} of {} in 300 s, {:.1} s off screen)",
                    outcome.hits,
                    targets.len(),
                    outcome.off_screen_secs
                );
            }
        }
        let gaps: &[usize] = if args.delays_only {
            &[]
        } else {
            &[10, 25, 50, 100]
        };
        for &gap in gaps {
            let failed = phases
                .par_iter()
                .map(|&phase| Ok(!fly(load()?.as_mut(), sim, &targets, 0, gap, phase).finished))
                .collect::<Result<Vec<bool>, policy::LoadError>>()?
                .into_iter()
                .filter(|&failed| failed)
                .count();
            println!(
                "{name}: stalls of {gap:>3} steps every 4 s: {failed}/{} flights do not finish",
                phases.len()
            );
        }
    }
    Ok(())
}
