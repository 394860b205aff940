//! `trainer targets`: a generated target set as an `x,y` CSV (sim-plane metres).

use std::path::PathBuf;

use trainer::TrainerConfig;
use vehicle_sim::targets;

use super::io::write_output;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seed of the ChaCha8 generator; the same seed gives the same set.
    #[arg(long)]
    seed: u64,
    /// Number of targets.
    #[arg(long, default_value_t = 200)]
    count: usize,
    /// Write to this file instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: Args, config: &TrainerConfig) -> anyhow::Result<()> {
    anyhow::ensure!(args.count > 0, "--count must be at least 1");
    let csv = targets::to_csv(&targets::generate(args.seed, args.count, config.targets));
    write_output(args.out.as_deref(), &csv)
}
