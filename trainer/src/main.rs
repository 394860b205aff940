//! `trainer`: target sets, the benchmark, training, and raw-speed measurement.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use policy::policy_file::{NeuralFile, Provenance};
use policy::{Policy, PolicyFile, PolicySource};
use trainer::progress::Progress;
use trainer::{TrainerConfig, benchmark, curve, distill, eval, neuro, qlearn};
use vehicle_sim::{State, targets};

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
    /// Train a policy and write its policy file, plus a learning curve `<out>.curve.png`.
    Train {
        #[command(subcommand)]
        algorithm: Algorithm,
    },
    /// Fly the benchmark: a policy through a target set for 120 s.
    Eval {
        /// `heuristic` (the seed's controller, gains from [heuristic]) or a policy file.
        #[arg(long)]
        policy: String,
        /// Target set CSV (`x,y` header).
        #[arg(long)]
        targets: PathBuf,
        /// Flight length, s (default: [eval] duration_secs, 120).
        #[arg(long)]
        duration_secs: Option<f64>,
        /// Upcoming targets the policy may see besides the current one, 0-8 (default: [eval]
        /// look_ahead, 8, what the autopilot feeds; 0 is the report's setting).
        #[arg(long)]
        look_ahead: Option<usize>,
        /// Start from this state instead of at rest at home: X,Y,VX,VY,PITCH,PITCH_RATE (m, m/s,
        /// rad, rad/s), as the autopilot logs it when a mission starts (`mission flown from
        /// ...`), to replay that SITL flight.
        #[arg(long, value_parser = parse_start_state, allow_hyphen_values = true)]
        start_state: Option<State>,
        /// Once the set is used up, hold at its last target, as the autopilot holds at a
        /// mission's last waypoint (default: [eval] hold_at_last, false: go to the origin, as
        /// the seed). With --start-state it replays a short SITL mission to its end.
        #[arg(long)]
        hold_at_last: bool,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Also record the flight to this rerun file (.rrd).
        #[arg(long)]
        rerun_save: Option<PathBuf>,
        /// Also write every decision to this CSV: `step` (0-based) and the state the policy
        /// acted on, its target and the thrusts, each number exact (the autopilot traces the
        /// same line with RUST_LOG=autopilot::decisions=trace), to find where a SITL flight
        /// and its replay part.
        #[arg(long, conflicts_with = "rerun_save")]
        decisions_csv: Option<PathBuf>,
    },
    /// Time every decision of a policy over a benchmark flight (p50, p99, max per 10 ms step),
    /// in wall time and in the thread's CPU time.
    BenchPolicy {
        /// `heuristic` or a policy file.
        #[arg(long)]
        policy: String,
        /// Target set CSV (`x,y` header).
        #[arg(long)]
        targets: PathBuf,
        /// Upcoming targets the policy may see, 0-8 (default 8, as the autopilot feeds).
        #[arg(long)]
        look_ahead: Option<usize>,
        #[arg(long)]
        json: bool,
    },
    /// The ceiling, searched: from the start and after each hit, several copies of an expert's
    /// planner fly on and the quickest is kept (an offline lower bound on the best
    /// achievable; README, "The ceiling per setting").
    Ceiling {
        /// Expert policy file (kind "expert"; a guided one flies with its network).
        #[arg(long)]
        policy: PathBuf,
        /// Target set CSV (`x,y` header).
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
    },
    /// Write an expert policy file that flies with a network (its `guide`; README, "An expert
    /// guided by the network"): the expert file's planner and model, the network file's
    /// network and provenance.
    Guide {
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

#[derive(Debug, Subcommand)]
enum Algorithm {
    /// Q-learning of the report's table policy ([qlearn] in the config).
    Qlearn(TrainArgs),
    /// Neuroevolution of the report's 8-64-2 network ([neuro] in the config), on all cores.
    Neuro(TrainArgs),
    /// Behaviour cloning with DAgger from the model-based expert into an MLP ([distill]).
    Distill(TrainArgs),
}

/// What every `train` subcommand takes.
#[derive(Debug, clap::Args)]
struct TrainArgs {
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

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        // Escape codes only for a terminal: a log redirected to a file stays plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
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
            look_ahead,
            start_state,
            hold_at_last,
            json,
            rerun_save,
            decisions_csv,
        } => {
            let set = read_targets(&targets)?;
            let mut settings = eval_settings(&config, duration_secs, look_ahead)?;
            settings.start_state = start_state.or(settings.start_state);
            settings.hold_at_last |= hold_at_last;
            let mut flier = load_policy(&policy, &config)?;
            let report = match (&rerun_save, &decisions_csv) {
                (_, Some(path)) => {
                    let (report, csv) =
                        eval::fly_with_decisions(flier.as_mut(), &config.sim(), &set, &settings);
                    write_output(Some(path), &csv)?;
                    report
                }
                (Some(path), None) => {
                    let mut log = open_log(path, &config)?;
                    trainer::telemetry::fly_logged(
                        &mut log,
                        flier.as_mut(),
                        &config.sim(),
                        &set,
                        &settings,
                    )
                }
                (None, None) => eval::fly(flier.as_mut(), &config.sim(), &set, &settings),
            };
            if json {
                let mut out = report.to_json(
                    &policy,
                    flier.name(),
                    &targets.display().to_string(),
                    set.len(),
                );
                if let Some(start) = settings.start_state {
                    out["start_state"] = serde_json::to_value(start)?;
                }
                if settings.hold_at_last {
                    out["hold_at_last"] = true.into();
                }
                println!("{out}");
            } else {
                println!("policy:             {policy} ({})", flier.name());
                println!(
                    "targets:            {} ({} targets)",
                    targets.display(),
                    set.len()
                );
                if let Some(start) = settings.start_state {
                    let values = start.to_array().map(|v| v.to_string()).join(",");
                    println!(
                        "start state:        {values} (x, y m; velocity m/s; pitch rad, rad/s)"
                    );
                }
                if settings.hold_at_last {
                    println!("after the last:     holds there (--hold-at-last)");
                }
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
                println!(
                    "thrust activity:    {:.4} mean |change| per step, {:.1}% of commands at 0 or 1",
                    report.thrust_change_per_step,
                    report.saturated_share * 100.0
                );
                if report.targets_exhausted {
                    println!("note: every target of the set was hit; use a longer set");
                }
            }
            Ok(())
        }
        Command::Train { algorithm } => train(algorithm, &config),
        Command::BenchPolicy {
            policy,
            targets,
            look_ahead,
            json,
        } => {
            let set = read_targets(&targets)?;
            let settings = eval_settings(&config, None, look_ahead)?;
            let mut flier = load_policy(&policy, &config)?;
            let times =
                trainer::bench::time_decisions(flier.as_mut(), &config.sim(), &set, &settings);
            if json {
                println!("{}", serde_json::to_string(&times)?);
            } else {
                println!(
                    "{policy} ({}): {} decisions, {} hits; per decision mean {:.0} us, p50 {:.0} us, p99 {:.0} us, max {:.0} us of a {:.0} us step (one core); in the thread's CPU time mean {:.0} us, p50 {:.0} us, p99 {:.0} us, max {:.0} us",
                    flier.name(),
                    times.decisions,
                    times.hits,
                    times.mean_us,
                    times.p50_us,
                    times.p99_us,
                    times.max_us,
                    times.budget_us,
                    times.cpu_mean_us,
                    times.cpu_p50_us,
                    times.cpu_p99_us,
                    times.cpu_max_us,
                );
            }
            Ok(())
        }
        Command::Ceiling {
            policy,
            targets,
            branches,
            legs,
            duration_secs,
            look_ahead,
            json,
        } => {
            let set = read_targets(&targets)?;
            let eval = eval_settings(&config, duration_secs, look_ahead)?;
            let PolicyFile::Expert(file) = policy::load_file(&policy)
                .with_context(|| format!("--policy {}", policy.display()))?
            else {
                anyhow::bail!("--policy {}: not an expert policy file", policy.display());
            };
            let expert = file
                .to_expert()
                .with_context(|| format!("--policy {}", policy.display()))?;
            let settings = trainer::ceiling::SearchSettings {
                branches,
                legs,
                eval,
            };
            let started = std::time::Instant::now();
            let report = trainer::ceiling::search(&expert, &config.sim(), &set, &settings)
                .context("--branches/--legs")?;
            let wall_secs = started.elapsed().as_secs_f64();
            if json {
                let mut out = serde_json::to_value(&report)?;
                out["policy"] = policy.display().to_string().into();
                out["targets"] = targets.display().to_string().into();
                out["branches"] = branches.into();
                out["legs"] = legs.into();
                out["look_ahead"] = eval.look_ahead.into();
                out["wall_secs"] = wall_secs.into();
                println!("{out}");
            } else {
                println!(
                    "{}, {}: {} hits, {:.2} s off screen, {:.4} change per step, {:.1}% at a limit ({branches} branches, {legs} legs, look-ahead {}; kept {:?}; {wall_secs:.0} s)",
                    policy.display(),
                    targets.display(),
                    report.hits,
                    report.out_of_bounds_secs,
                    report.thrust_change_per_step,
                    report.saturated_share * 100.0,
                    eval.look_ahead,
                    report.kept_branches,
                );
            }
            Ok(())
        }
        Command::Guide {
            expert,
            network,
            prefer_margin,
            replan_at_hit_steps,
            out,
        } => {
            let read = |path: &Path| {
                policy::load_file(path)
                    .with_context(|| format!("--expert/--network {}", path.display()))
            };
            let PolicyFile::Expert(mut file) = read(&expert)? else {
                anyhow::bail!("--expert {}: not an expert policy file", expert.display());
            };
            anyhow::ensure!(
                file.guide.is_none(),
                "--expert {}: has a guide already",
                expert.display()
            );
            let PolicyFile::Neural(network_file) = read(&network)? else {
                anyhow::bail!("--network {}: not a neural policy file", network.display());
            };
            if let Some(steps) = replan_at_hit_steps {
                file.planner.replan_at_hit_steps = steps;
            }
            file.guide = Some(policy::policy_file::ExpertGuide {
                prefer_margin,
                network: network_file,
            });
            let file = PolicyFile::Expert(file);
            // Refused here, with the reason, rather than when it is flown.
            file.to_policy()
                .with_context(|| format!("--network {} as the guide", network.display()))?;
            std::fs::write(&out, file.to_json_string())
                .with_context(|| format!("writing policy file {}", out.display()))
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

/// `heuristic`, or a policy file path.
fn load_policy(name: &str, config: &TrainerConfig) -> anyhow::Result<Box<dyn Policy>> {
    let source = PolicySource::parse(name);
    if let Some(path) = source.path()
        && !path.exists()
        && !name.ends_with(".json")
    {
        anyhow::bail!("--policy {name:?}: not `heuristic` and no such policy file");
    }
    Ok(policy::load(&source, config.heuristic)?)
}

fn open_log(path: &Path, config: &TrainerConfig) -> anyhow::Result<trainer::telemetry::Log> {
    Ok(trainer::telemetry::open(path, &config.world)?)
}

/// A progress bar on stderr (hidden when stderr is not a terminal). A run without one (a
/// log file, CI) keeps the messages as `trainer::progress` events at info level
/// (`RUST_LOG=trainer::progress=info`): a round's or checkpoint's figures are not lost.
struct Bar(indicatif::ProgressBar);

impl Progress for Bar {
    fn update(&self, done: u64, message: &str) {
        if self.0.is_hidden() {
            tracing::info!(target: "trainer::progress", done, "{message}");
        }
        self.0.set_position(done);
        self.0.set_message(message.to_owned());
    }
}

fn progress_bar(total: u64, unit: &str) -> Bar {
    let bar = indicatif::ProgressBar::new(total);
    let template =
        format!("{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {unit} ETA {{eta}}  {{msg}}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    Bar(bar)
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

fn train(algorithm: Algorithm, config: &TrainerConfig) -> anyhow::Result<()> {
    let sim = config.sim();
    let started = std::time::Instant::now();
    let (out, mut file, curve_points, steps, title, unit, rerun_save) = match algorithm {
        Algorithm::Qlearn(TrainArgs {
            out,
            seed,
            rerun_save,
        }) => {
            let mut q = config.qlearn.clone();
            q.seed = seed.unwrap_or(q.seed);
            let bar = progress_bar(q.episodes, "episodes");
            let outcome = qlearn::train(&q, &sim, config.targets, &bar);
            bar.0.finish();
            let provenance = provenance(
                "q-learning",
                q.seed,
                serde_json::to_value(&q)?,
                outcome.steps,
            );
            let file = qlearn::policy_file(&q, &outcome, provenance);
            (
                out,
                file,
                outcome.curve,
                outcome.steps,
                "Q-learning",
                "episodes",
                rerun_save,
            )
        }
        Algorithm::Neuro(TrainArgs {
            out,
            seed,
            rerun_save,
        }) => {
            let mut n = config.neuro.clone();
            n.seed = seed.unwrap_or(n.seed);
            let bar = progress_bar(n.generations / n.restarts * n.restarts, "generations");
            let outcome = neuro::train(&n, &sim, config.targets, &bar);
            bar.0.finish();
            tracing::info!(selection_hits = ?outcome.restart_selection_hits, "finalists compared (restarts, checkpoints)");
            let provenance = provenance(
                "neuroevolution",
                n.seed,
                serde_json::to_value(&n)?,
                outcome.steps,
            );
            let file = neuro::policy_file(&outcome, provenance);
            (
                out,
                file,
                outcome.curve,
                outcome.steps,
                "Neuroevolution",
                "generations",
                rerun_save,
            )
        }
        Algorithm::Distill(TrainArgs {
            out,
            seed,
            rerun_save,
        }) => {
            let mut d = config.distill.clone();
            d.seed = seed.unwrap_or(d.seed);
            let (title, iterations) = if d.finetune.generations == 0 {
                ("DAgger from the expert (reward: minus the error)", "rounds")
            } else {
                (
                    "DAgger, then ES fine-tuning (hits per 120 s; reward: minus the error, then the ES fitness)",
                    "rounds, then generations",
                )
            };
            let bar = progress_bar(d.rounds as u64, "rounds");
            let guide = match &d.teacher_guide {
                Some(path) => {
                    let file = policy::load_file(path)
                        .with_context(|| format!("[distill] teacher_guide {}", path.display()))?;
                    let PolicyFile::Neural(network) = file else {
                        anyhow::bail!(
                            "[distill] teacher_guide {}: not a neural policy file",
                            path.display()
                        );
                    };
                    Some(policy::policy_file::ExpertGuide {
                        prefer_margin: 0.0,
                        network,
                    })
                }
                None => None,
            };
            let outcome = distill::train(&d, guide.as_ref(), &sim, config.targets, &bar)?;
            bar.0.finish();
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
            let provenance = provenance("dagger", d.seed, serde_json::to_value(&d)?, outcome.steps);
            let file = PolicyFile::Neural(NeuralFile::from_mlp(
                outcome.policy.mlp(),
                &outcome.features,
                provenance,
            ));
            (
                out,
                file,
                outcome.curve,
                outcome.steps,
                title,
                iterations,
                rerun_save,
            )
        }
    };
    let wall_secs = started.elapsed().as_secs_f64();
    let mut policy = file.to_policy()?;
    let summary = benchmark::evaluate(policy.as_mut(), &sim, config.targets, &config.eval);
    if let Some(provenance) = file.provenance_mut() {
        provenance.training_wall_secs = wall_secs;
        provenance.benchmark = Some(summary.clone());
    }
    std::fs::write(&out, file.to_json_string())
        .with_context(|| format!("writing policy file {}", out.display()))?;
    if let Some(path) = &rerun_save {
        let mut log = open_log(path, config)?;
        trainer::telemetry::log_curve(&log, &curve_points);
        let set = targets::generate(
            benchmark::EVALUATION_SEEDS[0],
            benchmark::EVALUATION_SET_SIZE,
            config.targets,
        );
        let mut policy = file.to_policy()?;
        trainer::telemetry::fly_logged(&mut log, policy.as_mut(), &sim, &set, &config.eval);
        println!(
            "recorded the learning curve and a flight on set 101 to {}",
            path.display()
        );
    }
    let png = out.with_extension("curve.png");
    curve::write_png(&png, title, unit, &curve_points)?;
    println!("wrote {} and {}", out.display(), png.display());
    println!(
        "trained in {wall_secs:.1} s: {steps} model steps ({:.1} M steps/s)",
        steps as f64 / wall_secs / 1e6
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

/// `--start-state X,Y,VX,VY,PITCH,PITCH_RATE`: six finite numbers.
fn parse_start_state(text: &str) -> Result<State, String> {
    let values = text
        .split(',')
        .map(|v| match v.trim().parse::<f64>() {
            Ok(value) if value.is_finite() => Ok(value),
            _ => Err(format!("{v:?} is not a finite number")),
        })
        .collect::<Result<Vec<f64>, String>>()?;
    let count = values.len();
    let values: [f64; 6] = values
        .try_into()
        .map_err(|_| format!("{count} values, expected 6: X,Y,VX,VY,PITCH,PITCH_RATE"))?;
    Ok(State::from_array(values))
}

/// The config's [eval] with `--duration-secs` and `--look-ahead` applied.
fn eval_settings(
    config: &TrainerConfig,
    duration_secs: Option<f64>,
    look_ahead: Option<usize>,
) -> anyhow::Result<eval::EvalSettings> {
    let mut settings = config.eval;
    if let Some(secs) = duration_secs {
        anyhow::ensure!(
            secs.is_finite() && secs > 0.0,
            "--duration-secs {secs}: must be > 0"
        );
        settings.duration_secs = secs;
    }
    if let Some(n) = look_ahead {
        anyhow::ensure!(
            n <= policy::MAX_LOOK_AHEAD,
            "--look-ahead {n}: at most {}",
            policy::MAX_LOOK_AHEAD
        );
        settings.look_ahead = n;
    }
    Ok(settings)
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
