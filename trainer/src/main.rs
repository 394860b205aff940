//! `trainer`: target sets, the benchmark, and raw-speed measurement.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use autopilot::Heuristic;
use clap::{Parser, Subcommand};
use trainer::{TrainerConfig, eval};
use vehicle_sim::targets;

#[derive(Debug, Parser)]
#[command(version, about = "Offline learning and the benchmark for the 2D drone")]
struct Cli {
    /// TOML configuration ([model], [world], [heuristic], [eval], [targets]); defaults are
    /// the seed's and the report's values.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a generated target set as CSV (`x,y` header, one target per row).
    Targets {
        /// Seed of the ChaCha8 generator; the same seed gives the same set.
        #[arg(long)]
        seed: u64,
        /// Number of targets.
        #[arg(long, default_value_t = 200)]
        count: usize,
        /// Write to this file instead of stdout.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Fly the benchmark: a policy through a target set for 120 s.
    Eval {
        /// `heuristic` (the seed's controller, gains from [heuristic]).
        #[arg(long)]
        policy: String,
        /// Target set CSV (`x,y` header).
        #[arg(long)]
        targets: PathBuf,
        /// Flight length, s (default: [eval] duration_secs, 120).
        #[arg(long)]
        duration_secs: Option<f64>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Measure single-core steps per second of the model and of model + heuristic.
    BenchSim {
        /// Steps per measurement.
        #[arg(long, default_value_t = 200_000_000)]
        steps: u64,
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let config = TrainerConfig::load(cli.config.as_deref())?;
    match cli.command {
        Command::Targets { seed, count, out } => {
            anyhow::ensure!(count > 0, "--count must be at least 1");
            let csv = targets::to_csv(&targets::generate(seed, count, config.targets));
            write_output(out.as_deref(), &csv)
        }
        Command::Eval {
            policy,
            targets,
            duration_secs,
            json,
        } => {
            let set = read_targets(&targets)?;
            let mut settings = config.eval;
            if let Some(secs) = duration_secs {
                anyhow::ensure!(
                    secs.is_finite() && secs > 0.0,
                    "--duration-secs {secs}: must be > 0"
                );
                settings.duration_secs = secs;
            }
            let mut policy = match policy.as_str() {
                "heuristic" => Heuristic::new(config.heuristic)?,
                other => anyhow::bail!("--policy {other:?}: unknown policy (expected `heuristic`)"),
            };
            let report = eval::fly(&mut policy, &config.sim(), &set, &settings);
            if json {
                let out = serde_json::json!({
                    "policy": "heuristic",
                    "targets": targets.display().to_string(),
                    "target_count": set.len(),
                    "hits": report.hits,
                    "out_of_bounds_secs": report.out_of_bounds_secs,
                    "mean_secs_per_hit": report.mean_secs_per_hit,
                    "diverged": report.diverged,
                    "targets_exhausted": report.targets_exhausted,
                    "duration_secs": report.duration_secs,
                    "steps": report.steps,
                    "hit_steps": report.hit_steps,
                });
                println!("{out}");
            } else {
                println!("policy:             heuristic");
                println!(
                    "targets:            {} ({} targets)",
                    targets.display(),
                    set.len()
                );
                println!(
                    "duration:           {:.2} s ({} steps)",
                    report.duration_secs, report.steps
                );
                println!("hits:               {}", report.hits);
                println!("out of bounds:      {:.2} s", report.out_of_bounds_secs);
                match report.mean_secs_per_hit {
                    Some(secs) => println!("mean time per hit:  {secs:.2} s"),
                    None => println!("mean time per hit:  - (no hits)"),
                }
                println!(
                    "diverged:           {}",
                    if report.diverged { "yes" } else { "no" }
                );
                if report.targets_exhausted {
                    println!("note: every target of the set was hit; use a longer set");
                }
            }
            Ok(())
        }
        Command::BenchSim { steps, json } => {
            let results = trainer::bench::bench_sim(&config.sim(), steps);
            for r in &results {
                if json {
                    println!("{}", serde_json::to_string(r)?);
                } else {
                    println!(
                        "{:<26} {:>8.2} M steps/s  ({} steps in {:.3} s, one core)",
                        r.what,
                        r.steps_per_sec / 1e6,
                        r.steps,
                        r.wall_secs
                    );
                }
            }
            Ok(())
        }
    }
}

fn read_targets(path: &Path) -> anyhow::Result<Vec<vehicle_sim::Target>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading target set {}", path.display()))?;
    targets::parse_csv(&text).with_context(|| format!("target set {}", path.display()))
}

fn write_output(out: Option<&Path>, text: &str) -> anyhow::Result<()> {
    match out {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
        }
        None => std::io::stdout()
            .write_all(text.as_bytes())
            .context("writing to stdout"),
    }
}
