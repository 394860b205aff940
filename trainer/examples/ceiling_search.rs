//! The ceiling, searched: what the expert's planner could hit on a set if it could fly each
//! stretch several ways and keep the best: an offline optimiser that knows the whole set.
//!
//! At the start and after each hit, `--branches` copies of the planner (`Expert::branched`:
//! the same planner drawing other samples; branch 0 is the planner itself) fly on from the
//! same state until `--legs` more targets are hit; the branch that gets there in the fewest
//! steps (ties: the lower branch) is kept up to its first hit, and the search goes on from
//! there. Every step is the model's `step` on the eval loop (`trainer::Flight`, the look-ahead
//! `trainer eval` feeds), so the hits are a flight that exists; what no real-time policy has
//! is the hindsight of choosing among its futures. So it is a lower bound on the best
//! achievable, above the expert's own flight by what its sampling leaves on the table.
//!
//! Run: `cargo run --release -p trainer --example ceiling_search -- --policy
//! policies/expert.json --targets set-101.csv [--branches 4] [--legs 2]`. The branches fly in
//! parallel (rayon); the result is the same whatever the thread count.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use policy::{Expert, Policy, PolicyFile};
use rayon::prelude::*;
use trainer::Flight;
use vehicle_sim::{SimConfig, targets};

#[derive(Parser)]
struct Args {
    /// An expert policy file (`kind: "expert"`).
    #[arg(long)]
    policy: PathBuf,
    /// Target set CSV (`x,y` header).
    #[arg(long)]
    targets: PathBuf,
    /// Planner copies tried from each hit.
    #[arg(long, default_value_t = 4)]
    branches: u64,
    /// Hits each branch flies to before they are compared.
    #[arg(long, default_value_t = 2)]
    legs: usize,
    /// Flight length, s.
    #[arg(long, default_value_t = 120.0)]
    duration_secs: f64,
    /// Upcoming targets fed to the planner, as `trainer eval --look-ahead`.
    #[arg(long, default_value_t = 8)]
    look_ahead: usize,
}

/// Where a branch got: its hits and steps, and the flight and planner at its first hit.
struct Branch<'a> {
    hits: usize,
    steps: usize,
    off_screen_steps: u32,
    at_first_hit: Option<(Flight<'a>, Expert, usize, u32)>,
    at_end: (Flight<'a>, Expert),
}

fn fly_branch<'a>(
    flight: &Flight<'a>,
    expert: Expert,
    legs: usize,
    steps_left: usize,
) -> Branch<'a> {
    let mut flight = flight.clone();
    let mut expert = expert;
    let (mut hits, mut steps, mut off_screen_steps) = (0, 0, 0u32);
    let mut at_first_hit = None;
    while steps < steps_left && hits < legs {
        let step = flight.step(|observation| expert.act(observation));
        steps += 1;
        off_screen_steps += u32::from(!step.in_bounds);
        if step.hit {
            hits += 1;
            if hits == 1 {
                at_first_hit = Some((flight.clone(), expert.clone(), steps, off_screen_steps));
            }
        }
        if flight.is_exhausted() {
            break;
        }
    }
    Branch {
        hits,
        steps,
        off_screen_steps,
        at_first_hit,
        at_end: (flight, expert),
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    anyhow::ensure!(args.branches >= 1, "--branches must be at least 1");
    anyhow::ensure!(args.legs >= 1, "--legs must be at least 1");
    let file = policy::load_file(&args.policy)?;
    let PolicyFile::Expert(expert_file) = file else {
        anyhow::bail!("{}: not an expert policy file", args.policy.display());
    };
    let mut expert = expert_file
        .to_expert()
        .with_context(|| args.policy.display().to_string())?;
    let text = std::fs::read_to_string(&args.targets)
        .with_context(|| format!("reading {}", args.targets.display()))?;
    let set = targets::parse_csv(&text)
        .with_context(|| format!("target set {}", args.targets.display()))?;
    let sim = SimConfig::default();
    let total_steps = trainer::eval::step_count(args.duration_secs, sim.model.dt_secs) as usize;

    let started = std::time::Instant::now();
    expert.reset();
    let mut flight = Flight::new(&sim, &set, 0).with_look_ahead(args.look_ahead);
    let (mut steps_done, mut off_screen_steps) = (0usize, 0u32);
    let mut hit_steps = Vec::new();
    let mut kept_branches = vec![0u64; args.branches as usize];
    while steps_done < total_steps && !flight.is_exhausted() {
        let steps_left = total_steps - steps_done;
        let branches: Vec<Branch> = (0..args.branches)
            .into_par_iter()
            .map(|k| fly_branch(&flight, expert.branched(k), args.legs, steps_left))
            .collect();
        // Most hits, then fewest steps, then the lowest branch (min_by keeps the first).
        let (k, best) = branches
            .into_iter()
            .enumerate()
            .min_by_key(|(_, b)| (std::cmp::Reverse(b.hits), b.steps))
            .expect("at least one branch");
        kept_branches[k] += 1;
        match best.at_first_hit {
            Some((at, planner, steps, off)) => {
                flight = at;
                expert = planner;
                steps_done += steps;
                off_screen_steps += off;
                hit_steps.push(steps_done - 1);
            }
            None => {
                // No hit before the end: the flight ends on this branch.
                (flight, expert) = best.at_end;
                steps_done += best.steps;
                off_screen_steps += best.off_screen_steps;
            }
        }
    }
    let report = serde_json::json!({
        "policy": args.policy.display().to_string(),
        "targets": args.targets.display().to_string(),
        "branches": args.branches,
        "legs": args.legs,
        "look_ahead": args.look_ahead,
        "hits": flight.hits(),
        "out_of_bounds_secs": f64::from(off_screen_steps) * sim.model.dt_secs,
        "steps": steps_done,
        "hit_steps": hit_steps,
        "kept_branches": kept_branches,
        "wall_secs": started.elapsed().as_secs_f64(),
    });
    println!("{report}");
    Ok(())
}
