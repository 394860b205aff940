//! The `trainer` command line: one module per subcommand, each an `Args` struct and a `run`.
//! [`run`] only dispatches; what is shared (reading target sets and policies, the [eval]
//! overrides, writing output) is in [`io`].

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use trainer::TrainerConfig;

mod bench;
mod ceiling;
mod eval;
mod guide;
mod io;
mod progress_bar;
mod targets;
mod train;

#[derive(Debug, Parser)]
#[command(version, about = "Offline learning and the benchmark for the 2D drone")]
pub struct Cli {
    /// TOML configuration ([model], [world], [heuristic], [eval], [targets]); defaults are
    /// the seed's and the report's values.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// `eval` (or `train neuro`, each fitness flight its own draws) in a disturbed world: a preset (calm, breeze, gusty, noisy, sluggish,
    /// heavy, storm) or a TOML file of the [disturbances] table's fields; replaces the
    /// config's [disturbances] (docs/disturbances.md).
    #[arg(long, global = true)]
    disturbances: Option<String>,
    /// Seed of the disturbances' draws (default: the table's `seed`, 0).
    #[arg(long, global = true)]
    disturbance_seed: Option<u64>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a generated target set as CSV (`x,y` header, one target per row).
    Targets(targets::Args),
    /// Train a policy and write its policy file, plus a learning curve `<out>.curve.png`.
    Train {
        #[command(subcommand)]
        algorithm: train::Algorithm,
    },
    /// Fly the benchmark: a policy through a target set for 120 s.
    // Boxed: its start estimate is 576 bytes.
    Eval(Box<eval::Args>),
    /// Time every decision of a policy over a benchmark flight (p50, p99, max per 10 ms step),
    /// in wall time and in the thread's CPU time.
    BenchPolicy(bench::PolicyArgs),
    /// The ceiling, searched: from the start and after each hit, several copies of an expert's
    /// planner fly on and the quickest is kept (an offline lower bound on the best
    /// achievable; docs/results.md, "The ceiling of each setting").
    Ceiling(ceiling::Args),
    /// Write an expert policy file that flies with a network (its `guide`; docs/trainer.md):
    /// the expert file's planner and model, the network file's network and provenance.
    Guide(guide::Args),
    /// Measure single-core steps per second of the model and of model + heuristic.
    BenchSim(bench::SimArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    let mut config = TrainerConfig::load(cli.config.as_deref())?;
    if let Some(arg) = &cli.disturbances {
        config.disturbances = vehicle_sim::Disturbances::from_arg(arg)?;
    }
    if let Some(seed) = cli.disturbance_seed {
        config.disturbances.seed = seed;
    }
    // The benchmark flight, the evolution strategy's fitness flights and the distillation's
    // labelling and fine-tuning flights step the disturbances everywhere they step the model;
    // Q-learning's episodes do not yet, and a half-disturbed run would mislead.
    let disturbed_ok = matches!(
        cli.command,
        Command::Eval(_)
            | Command::Train {
                algorithm: train::Algorithm::Neuro(_) | train::Algorithm::Distill(_)
            }
    );
    if !config.disturbances.is_calm() && !disturbed_ok {
        anyhow::bail!(
            "disturbances (--disturbances or [disturbances]) are flown by `trainer eval`, \
             `trainer train neuro` and `trainer train distill` only so far; Q-learning does \
             not take them yet"
        );
    }
    match cli.command {
        Command::Targets(args) => targets::run(args, &config),
        Command::Train { algorithm } => train::run(algorithm, &config),
        Command::Eval(args) => eval::run(*args, &config),
        Command::BenchPolicy(args) => bench::run_policy(args, &config),
        Command::Ceiling(args) => ceiling::run(args, &config),
        Command::Guide(args) => guide::run(args),
        Command::BenchSim(args) => bench::run_sim(args, &config),
    }
}
