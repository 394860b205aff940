//! `trainer eval`: the benchmark flight of one policy through one target set.

use std::path::PathBuf;

use trainer::eval::{self, EvalSummary};
use trainer::{FlightReport, TrainerConfig};
use vehicle_sim::State;

use super::io::{
    eval_settings, load_policy, open_log, parse_finite_list, parse_start_state, read_targets,
    write_output,
};

/// `--start-estimate V1,...,V44`: finite numbers, a whole estimate.
fn parse_estimate(text: &str) -> Result<vehicle_sim::estimator::Estimate, String> {
    let values = parse_finite_list(text)?;
    vehicle_sim::estimator::Estimate::from_values(&values).ok_or_else(|| {
        format!(
            "{} values, expected 44: the mean (8), then the covariance's upper triangle (36)",
            values.len()
        )
    })
}

/// `--start-motors L,R`: two numbers in [0, 1].
fn parse_motors(text: &str) -> Result<[f64; 2], String> {
    let values = parse_finite_list(text)?;
    if let Some(v) = values.iter().find(|v| !(0.0..=1.0).contains(*v)) {
        return Err(format!("{v} is not a number in [0, 1]"));
    }
    let count = values.len();
    values
        .try_into()
        .map_err(|_| format!("{count} values, expected 2: LEFT,RIGHT"))
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// `heuristic` (the seed's controller, gains from [heuristic]) or a policy file.
    #[arg(long)]
    policy: String,
    /// Target set: an `x,y` CSV, or a mission file (`.plan`, `.waypoints`, `lat,lon,alt` CSV)
    /// whose waypoints are placed as the autopilot places them (docs/sitl.md, "Mission files").
    /// Several sets (`--targets A B C`) are flown in lockstep, one batched pass a step for a
    /// network, and reported one after another (with --json, one object a line), each as it
    /// is alone.
    #[arg(long, num_args = 1.., required = true)]
    targets: Vec<PathBuf>,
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
    /// With --disturbances: join them at this sim step (the true --start-state there), as
    /// the autopilot logs it when a mission starts, to replay a disturbed SITL flight.
    #[arg(long)]
    disturbance_step: Option<u64>,
    /// With motor lag: each motor's lagged command at the start, L,R (fraction of full
    /// thrust; default 0.5,0.5), as the autopilot logs it when a mission starts.
    #[arg(long, value_parser = parse_motors)]
    start_motors: Option<[f64; 2]>,
    /// With noisy sensors: the estimator's state at the start, 44 numbers (mean, then the
    /// covariance's upper triangle), as the autopilot logs it when a mission starts.
    #[arg(long, value_parser = parse_estimate, allow_hyphen_values = true)]
    start_estimate: Option<vehicle_sim::estimator::Estimate>,
    /// With noisy sensors, fly their readings as they come, without the estimator (as the
    /// autopilot does without --sensors).
    #[arg(long)]
    raw_readings: bool,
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
}

pub fn run(args: Args, config: &TrainerConfig) -> anyhow::Result<()> {
    let sets = args
        .targets
        .iter()
        .map(|path| read_targets(path, config))
        .collect::<anyhow::Result<Vec<_>>>()?;
    anyhow::ensure!(
        sets.len() == 1 || (args.rerun_save.is_none() && args.decisions_csv.is_none()),
        "--rerun-save and --decisions-csv record one flight: give one --targets set"
    );
    let mut settings = eval_settings(config, args.duration_secs, args.look_ahead)?;
    settings.start_state = args.start_state.or(settings.start_state);
    settings.hold_at_last |= args.hold_at_last;
    settings.disturbance_step = args.disturbance_step.unwrap_or(settings.disturbance_step);
    settings.start_motors = args.start_motors.or(settings.start_motors);
    settings.start_estimate = args.start_estimate;
    settings.raw_readings |= args.raw_readings;
    let mut flier = load_policy(&args.policy, config)?;
    let sim = config.sim();
    let reports: Vec<FlightReport> = match (&args.rerun_save, &args.decisions_csv) {
        (_, Some(path)) => {
            let (report, csv) = eval::fly_with_decisions(flier.as_mut(), &sim, &sets[0], &settings);
            write_output(Some(path), &csv)?;
            vec![report]
        }
        (Some(path), None) => {
            let mut log = open_log(path, config, trainer::telemetry::Contents::Flight)?;
            vec![trainer::telemetry::fly_logged(
                &mut log,
                flier.as_mut(),
                &sim,
                &sets[0],
                &settings,
            )]
        }
        (None, None) => {
            let sets: Vec<&[_]> = sets.iter().map(Vec::as_slice).collect();
            eval::fly_sets(flier.as_mut(), &sim, &sets, &settings)
        }
    };
    for ((report, path), set) in reports.iter().zip(&args.targets).zip(&sets) {
        let targets = path.display().to_string();
        let summary = EvalSummary {
            report,
            policy: &args.policy,
            policy_kind: flier.name(),
            targets: &targets,
            target_count: set.len(),
            settings: &settings,
            disturbances: &sim.disturbances,
        };
        if args.json {
            println!("{}", summary.to_json());
        } else {
            print!("{summary}");
        }
    }
    Ok(())
}
