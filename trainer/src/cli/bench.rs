//! `trainer bench-sim` and `trainer bench-policy`: raw speed of the model and of a policy's
//! decisions ([`trainer::speed`]).

use std::path::PathBuf;

use trainer::TrainerConfig;

use super::io::{eval_settings, load_policy, read_targets};

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Steps per measurement.
    #[arg(long, default_value_t = 200_000_000)]
    steps: u64,
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
pub struct PolicyArgs {
    /// `heuristic` or a policy file.
    #[arg(long)]
    policy: String,
    /// Target set: an `x,y` CSV, or a mission file (`.plan`, `.waypoints`, `lat,lon,alt` CSV)
    /// whose waypoints are placed as the autopilot places them (docs/sitl.md, "Mission files").
    #[arg(long)]
    targets: PathBuf,
    /// Upcoming targets the policy may see, 0-8 (default 8, as the autopilot feeds).
    #[arg(long)]
    look_ahead: Option<usize>,
    #[arg(long)]
    json: bool,
}

pub fn run_sim(args: SimArgs, config: &TrainerConfig) -> anyhow::Result<()> {
    for result in trainer::speed::bench_sim(&config.sim(), args.steps) {
        if args.json {
            println!("{}", serde_json::to_string(&result)?);
        } else {
            println!("{result}");
        }
    }
    Ok(())
}

pub fn run_policy(args: PolicyArgs, config: &TrainerConfig) -> anyhow::Result<()> {
    let set = read_targets(&args.targets, config)?;
    let settings = eval_settings(config, None, args.look_ahead)?;
    let mut flier = load_policy(&args.policy, config)?;
    let times = trainer::speed::time_decisions(flier.as_mut(), &config.sim(), &set, &settings);
    if args.json {
        println!("{}", serde_json::to_string(&times)?);
    } else {
        println!("{} ({}): {times}", args.policy, flier.name());
    }
    Ok(())
}
