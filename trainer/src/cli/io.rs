//! What several subcommands share: target sets and policies read with the file named in the
//! error, the [eval] settings with their command-line overrides, output to a file or stdout.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use policy::{Policy, PolicySource};
use sitl_link::frames::Home;
use trainer::{EvalSettings, TrainerConfig};
use vehicle_sim::{State, Target};

/// `heuristic`, or a policy file path.
pub fn load_policy(name: &str, config: &TrainerConfig) -> anyhow::Result<Box<dyn Policy>> {
    let source = PolicySource::parse(name);
    if let Some(path) = source.path()
        && !path.exists()
        && !name.ends_with(".json")
    {
        anyhow::bail!("--policy {name:?}: not `heuristic` and no such policy file");
    }
    Ok(policy::load(&source, config.heuristic)?)
}

/// A target set, or a mission file's waypoints placed against the autopilot's default home
/// (PX4 SITL's) and checked against the config's world.
pub fn read_targets(path: &Path, config: &TrainerConfig) -> anyhow::Result<Vec<Target>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading target set {}", path.display()))?;
    trainer::target_file::parse(path, &text, &config.world, &Home::default())
        .with_context(|| format!("target set {}", path.display()))
}

pub fn write_output(out: Option<&Path>, text: &str) -> anyhow::Result<()> {
    match out {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
        }
        None => std::io::stdout()
            .write_all(text.as_bytes())
            .context("writing to stdout"),
    }
}

/// The config's [eval] with `--duration-secs` and `--look-ahead` applied.
pub fn eval_settings(
    config: &TrainerConfig,
    duration_secs: Option<f64>,
    look_ahead: Option<usize>,
) -> anyhow::Result<EvalSettings> {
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

/// A comma-separated list of finite numbers (the command line's states and estimates).
pub fn parse_finite_list(text: &str) -> Result<Vec<f64>, String> {
    text.split(',')
        .map(|v| match v.trim().parse::<f64>() {
            Ok(value) if value.is_finite() => Ok(value),
            _ => Err(format!("{v:?} is not a finite number")),
        })
        .collect()
}

/// `--start-state X,Y,VX,VY,PITCH,PITCH_RATE`: six finite numbers.
pub fn parse_start_state(text: &str) -> Result<State, String> {
    let values = parse_finite_list(text)?;
    let count = values.len();
    let values: [f64; 6] = values
        .try_into()
        .map_err(|_| format!("{count} values, expected 6: X,Y,VX,VY,PITCH,PITCH_RATE"))?;
    Ok(State::from_array(values))
}

/// A rerun recording for `--rerun-save`.
pub fn open_log(
    path: &Path,
    config: &TrainerConfig,
    contents: trainer::telemetry::Contents,
) -> anyhow::Result<trainer::telemetry::Log> {
    Ok(trainer::telemetry::open(path, &config.world, contents)?)
}
