//! `trainer train qlearn | neuro | distill`: run a learner, then write its policy file (with
//! provenance and the benchmark on the evaluation sets), its learning curve and, if asked, a
//! rerun recording.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Subcommand;
use policy::PolicyFile;
use policy::policy_file::{ExpertGuide, NeuralFile, Provenance};
use trainer::curve::CurvePoint;
use trainer::{TrainerConfig, benchmark, curve, distill, neuro, qlearn};
use vehicle_sim::targets;

use super::io::open_log;
use super::progress_bar::Bar;

#[derive(Debug, Subcommand)]
pub enum Algorithm {
    /// Q-learning of the report's table policy ([qlearn] in the config).
    Qlearn(TrainArgs),
    /// Neuroevolution of the report's 8-64-2 network ([neuro] in the config), on all cores.
    Neuro(TrainArgs),
    /// Behaviour cloning with DAgger from the model-based expert into an MLP ([distill]).
    Distill(TrainArgs),
}

/// What every `train` subcommand takes.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Policy file to write (JSON).
    #[arg(long)]
    out: PathBuf,
    /// Training seed (default: the config's seed, 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Also record the learning curve and a flight on evaluation set 101 to rerun (.rrd).
    #[arg(long)]
    rerun_save: Option<PathBuf>,
}

/// What a learner hands back: its policy file (provenance without the benchmark yet) and its
/// learning curve with the labels of its plot.
struct Trained {
    file: PolicyFile,
    curve: Vec<CurvePoint>,
    steps: u64,
    title: &'static str,
    unit: &'static str,
}

pub fn run(algorithm: Algorithm, config: &TrainerConfig) -> anyhow::Result<()> {
    let started = Instant::now();
    let (args, trained) = match algorithm {
        Algorithm::Qlearn(args) => {
            let trained = train_qlearn(&args, config)?;
            (args, trained)
        }
        Algorithm::Neuro(args) => {
            let trained = train_neuro(&args, config)?;
            (args, trained)
        }
        Algorithm::Distill(args) => {
            let trained = train_distill(&args, config)?;
            (args, trained)
        }
    };
    let wall_secs = started.elapsed().as_secs_f64();
    finish(&args, trained, wall_secs, config)
}

fn train_qlearn(args: &TrainArgs, config: &TrainerConfig) -> anyhow::Result<Trained> {
    let mut q = config.qlearn.clone();
    q.seed = args.seed.unwrap_or(q.seed);
    let bar = Bar::new(q.episodes, "episodes");
    let outcome = qlearn::train(&q, &config.sim(), config.targets, &bar);
    bar.finish();
    let provenance = provenance(
        "q-learning",
        q.seed,
        serde_json::to_value(&q)?,
        outcome.steps,
    );
    Ok(Trained {
        file: qlearn::policy_file(&q, &outcome, provenance),
        steps: outcome.steps,
        curve: outcome.curve,
        title: "Q-learning",
        unit: "episodes",
    })
}

fn train_neuro(args: &TrainArgs, config: &TrainerConfig) -> anyhow::Result<Trained> {
    let mut n = config.neuro.clone();
    n.seed = args.seed.unwrap_or(n.seed);
    let bar = Bar::new(n.generations / n.restarts * n.restarts, "generations");
    let outcome = neuro::train(&n, &config.sim(), config.targets, &bar);
    bar.finish();
    tracing::info!(selection_hits = ?outcome.restart_selection_hits, "finalists compared (restarts, checkpoints)");
    let mut hyperparameters = serde_json::to_value(&n)?;
    if !config.disturbances.is_calm() {
        // Domain randomisation: the world it was trained in is part of how it was made.
        hyperparameters["disturbances"] = serde_json::to_value(config.disturbances)?;
    }
    let provenance = provenance("neuroevolution", n.seed, hyperparameters, outcome.steps);
    Ok(Trained {
        file: neuro::policy_file(&outcome, provenance),
        steps: outcome.steps,
        curve: outcome.curve,
        title: "Neuroevolution",
        unit: "generations",
    })
}

fn train_distill(args: &TrainArgs, config: &TrainerConfig) -> anyhow::Result<Trained> {
    let mut d = config.distill.clone();
    d.seed = args.seed.unwrap_or(d.seed);
    let (title, unit) = if d.finetune.generations == 0 {
        ("DAgger from the expert (reward: minus the error)", "rounds")
    } else {
        (
            "DAgger, then ES fine-tuning (hits per 120 s; reward: minus the error, then the ES fitness)",
            "rounds, then generations",
        )
    };
    let guide = teacher_guide(&d)?;
    let bar = Bar::new(d.rounds as u64, "rounds");
    let outcome = distill::train(&d, guide.as_ref(), &config.sim(), config.targets, &bar)?;
    bar.finish();
    tracing::info!(
        selection_hits = ?outcome.round_selection_hits,
        validation_hits = ?outcome.round_validation_hits,
        kept_round = outcome.kept_round,
        kept_generation = ?outcome.kept_generation,
        fit_errors = ?outcome.curve.iter().take(d.rounds).map(|p| -p.mean_reward).collect::<Vec<_>>(),
        labels = outcome.labels,
        teacher_steps = outcome.teacher_steps,
        "rounds compared on the validation sets"
    );
    let mut hyperparameters = serde_json::to_value(&d)?;
    if !config.disturbances.is_calm() {
        // Domain randomisation: the world it was trained in is part of how it was made.
        hyperparameters["disturbances"] = serde_json::to_value(config.disturbances)?;
    }
    let provenance = provenance("dagger", d.seed, hyperparameters, outcome.steps);
    Ok(Trained {
        file: PolicyFile::Neural(NeuralFile::from_mlp(
            outcome.policy.mlp(),
            &outcome.features,
            provenance,
        )),
        steps: outcome.steps,
        curve: outcome.curve,
        title,
        unit,
    })
}

/// `[distill] teacher_guide`: the network the teacher plans from, if any.
fn teacher_guide(d: &distill::DistillConfig) -> anyhow::Result<Option<ExpertGuide>> {
    let Some(path) = &d.teacher_guide else {
        return Ok(None);
    };
    let file = policy::load_file(path)
        .with_context(|| format!("[distill] teacher_guide {}", path.display()))?;
    let PolicyFile::Neural(network) = file else {
        anyhow::bail!(
            "[distill] teacher_guide {}: not a neural policy file",
            path.display()
        );
    };
    Ok(Some(ExpertGuide {
        prefer_margin: 0.0,
        network,
    }))
}

/// Benchmarks the trained policy on the evaluation sets into its provenance, writes the file,
/// the recording and the curve, and prints what was done.
fn finish(
    args: &TrainArgs,
    mut trained: Trained,
    wall_secs: f64,
    config: &TrainerConfig,
) -> anyhow::Result<()> {
    // The benchmark in the provenance is the report's, in still air, whatever the training
    // world was.
    let sim = vehicle_sim::SimConfig {
        disturbances: vehicle_sim::Disturbances::CALM,
        ..config.sim()
    };
    let mut policy = trained.file.to_policy()?;
    let summary = benchmark::evaluate(policy.as_mut(), &sim, config.targets, &config.eval);
    if let Some(provenance) = trained.file.provenance_mut() {
        provenance.training_wall_secs = wall_secs;
        provenance.benchmark = Some(summary.clone());
    }
    let out = &args.out;
    std::fs::write(out, trained.file.to_json_string())
        .with_context(|| format!("writing policy file {}", out.display()))?;
    if let Some(path) = &args.rerun_save {
        let mut log = open_log(path, config, trainer::telemetry::Contents::Training)?;
        trainer::telemetry::log_curve(&log, &trained.curve);
        let set = targets::generate(
            benchmark::EVALUATION_SEEDS[0],
            benchmark::EVALUATION_SET_SIZE,
            config.targets,
        );
        let mut policy = trained.file.to_policy()?;
        trainer::telemetry::fly_logged(&mut log, policy.as_mut(), &sim, &set, &config.eval);
        println!(
            "recorded the learning curve and a flight on set 101 to {}",
            path.display()
        );
    }
    let png = out.with_extension("curve.png");
    curve::write_png(&png, trained.title, trained.unit, &trained.curve)?;
    println!("wrote {} and {}", out.display(), png.display());
    println!(
        "trained in {wall_secs:.1} s: {} model steps ({:.1} M steps/s)",
        trained.steps,
        trained.steps as f64 / wall_secs / 1e6
    );
    for set in &summary.sets {
        println!(
            "evaluation set seed {}: {} hits, {:.2} s out of bounds{}",
            set.target_seed,
            set.hits,
            set.out_of_bounds_secs,
            if set.diverged { ", diverged" } else { "" }
        );
    }
    Ok(())
}

fn provenance(
    algorithm: &str,
    seed: u64,
    hyperparameters: serde_json::Value,
    steps: u64,
) -> Provenance {
    Provenance {
        algorithm: algorithm.into(),
        seed,
        hyperparameters,
        git_revision: git_revision(),
        training_wall_secs: 0.0,
        training_steps: steps,
        created_by: format!("trainer {}", env!("CARGO_PKG_VERSION")),
        benchmark: None,
    }
}

/// The commit of the working tree when run inside one, `-dirty` when tracked files differ
/// from it. Trained outputs (`policies/*.json`, `*.png`) do not count: they are what training
/// writes, so retraining both shipped policies would otherwise mark the second one dirty.
fn git_revision() -> Option<String> {
    let git = |args: &[&str]| {
        let out = std::process::Command::new("git").args(args).output().ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
    };
    let commit = git(&["rev-parse", "--short", "HEAD"]).filter(|s| !s.is_empty())?;
    let changed = git(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        ":/",
        ":(exclude,top)policies/*.json",
        ":(exclude,glob,top)**/*.png",
    ])?;
    Some(if changed.is_empty() {
        commit
    } else {
        format!("{commit}-dirty")
    })
}
