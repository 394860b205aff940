//! `trainer ceiling`: the best of an expert's branched futures on a set ([`trainer::ceiling`]).

use std::path::PathBuf;

use anyhow::Context;
use policy::PolicyFile;
use trainer::TrainerConfig;
use trainer::ceiling::SearchSettings;

use super::io::{eval_settings, read_targets};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Expert policy file (kind "expert"; a guided one flies with its network).
    #[arg(long)]
    policy: PathBuf,
    /// Target set: an `x,y` CSV, or a mission file (`.plan`, `.waypoints`, `lat,lon,alt` CSV)
    /// whose waypoints are placed as the autopilot places them (docs/sitl.md, "Mission files").
    #[arg(long)]
    targets: PathBuf,
    /// Planner copies tried from each hit (1: the planner's own flight, as `eval`).
    #[arg(long, default_value_t = 4)]
    branches: u64,
    /// Hits each copy flies to before they are compared (1: the choice never sees a
    /// target before it is current).
    #[arg(long, default_value_t = 2)]
    legs: usize,
    /// Flight length, s (default: [eval] duration_secs, 120).
    #[arg(long)]
    duration_secs: Option<f64>,
    /// Upcoming targets the planner may see, 0-8 (default: [eval] look_ahead, 8).
    #[arg(long)]
    look_ahead: Option<usize>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args, config: &TrainerConfig) -> anyhow::Result<()> {
    let set = read_targets(&args.targets, config)?;
    let eval = eval_settings(config, args.duration_secs, args.look_ahead)?;
    let policy = &args.policy;
    let PolicyFile::Expert(file) =
        policy::load_file(policy).with_context(|| format!("--policy {}", policy.display()))?
    else {
        anyhow::bail!("--policy {}: not an expert policy file", policy.display());
    };
    let expert = file
        .to_expert()
        .with_context(|| format!("--policy {}", policy.display()))?;
    let settings = SearchSettings {
        branches: args.branches,
        legs: args.legs,
        eval,
    };
    let started = std::time::Instant::now();
    let report = trainer::ceiling::search(&expert, &config.sim(), &set, &settings)
        .context("--branches/--legs")?;
    let wall_secs = started.elapsed().as_secs_f64();
    if args.json {
        let mut out = serde_json::to_value(&report)?;
        out["policy"] = policy.display().to_string().into();
        out["targets"] = args.targets.display().to_string().into();
        out["branches"] = args.branches.into();
        out["legs"] = args.legs.into();
        out["look_ahead"] = eval.look_ahead.into();
        out["wall_secs"] = wall_secs.into();
        println!("{out}");
    } else {
        println!(
            "{}, {}: {report} ({} branches, {} legs, look-ahead {}; kept {:?}; {wall_secs:.0} s)",
            policy.display(),
            args.targets.display(),
            args.branches,
            args.legs,
            eval.look_ahead,
            report.kept_branches,
        );
    }
    Ok(())
}
