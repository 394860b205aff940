//! `trainer guide`: an expert file that flies with a network as its guide.

use std::path::{Path, PathBuf};

use anyhow::Context;
use policy::PolicyFile;
use policy::policy_file::ExpertGuide;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Expert policy file (kind "expert", without a guide).
    #[arg(long)]
    expert: PathBuf,
    /// Neural policy file of an MLP (`layers`) reading at most the expert's look-ahead.
    #[arg(long)]
    network: PathBuf,
    /// Cost units the network's flight may exceed the plan's best by and still fly the
    /// knot (0: only when it is at least as good).
    #[arg(long, default_value_t = 8.0)]
    prefer_margin: f64,
    /// Set the planner's `replan_at_hit_steps` (the steps the network flies after a hit
    /// while the plan is made); default: the expert file's.
    #[arg(long)]
    replan_at_hit_steps: Option<usize>,
    /// Policy file to write.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let read = |path: &Path| {
        policy::load_file(path).with_context(|| format!("--expert/--network {}", path.display()))
    };
    let PolicyFile::Expert(mut file) = read(&args.expert)? else {
        anyhow::bail!(
            "--expert {}: not an expert policy file",
            args.expert.display()
        );
    };
    anyhow::ensure!(
        file.guide.is_none(),
        "--expert {}: has a guide already",
        args.expert.display()
    );
    let PolicyFile::Neural(network) = read(&args.network)? else {
        anyhow::bail!(
            "--network {}: not a neural policy file",
            args.network.display()
        );
    };
    if let Some(steps) = args.replan_at_hit_steps {
        file.planner.replan_at_hit_steps = steps;
    }
    file.guide = Some(ExpertGuide {
        prefer_margin: args.prefer_margin,
        network,
    });
    let file = PolicyFile::Expert(file);
    // Refused here, with the reason, rather than when it is flown.
    file.to_policy()
        .with_context(|| format!("--network {} as the guide", args.network.display()))?;
    std::fs::write(&args.out, file.to_json_string())
        .with_context(|| format!("writing policy file {}", args.out.display()))
}
