//! The trainer's rerun output, on request: a benchmark flight and learning curves. With the
//! `rerun` feature a [`Log`] is a rerun recording; without it no `Log` can be opened (the
//! error says how to build with it), so nothing else in the trainer needs a feature switch.

use std::path::{Path, PathBuf};

use policy::Policy;
use vehicle_sim::{SimConfig, Target, World};

use crate::curve::CurvePoint;
use crate::eval::{EvalSettings, FlightReport};

/// Why a recording could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("opening rerun recording {path}: {reason}")]
    Open { path: PathBuf, reason: String },
}

#[cfg(feature = "rerun")]
pub use recording::FlightLog as Log;

/// A recording; this build has none (built without the `rerun` feature).
#[cfg(not(feature = "rerun"))]
#[derive(Debug)]
pub enum Log {}

/// What a recording holds, which sets the layout it opens with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contents {
    /// A benchmark flight (`trainer eval`).
    Flight,
    /// A learning curve and a flight (`trainer train`).
    Training,
}

/// Opens a `.rrd` recording at `path` of flights in `world`.
pub fn open(path: &Path, world: &World, contents: Contents) -> Result<Log, LogError> {
    #[cfg(feature = "rerun")]
    {
        let sink = recording::Sink::Save(path.to_path_buf());
        let layout = match contents {
            Contents::Flight => recording::Layout::Flight,
            Contents::Training => recording::Layout::Training,
        };
        Log::open_with("learning_to_fly_trainer", &sink, world, layout).map_err(|e| {
            LogError::Open {
                path: path.to_path_buf(),
                reason: e.to_string(),
            }
        })
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (world, contents);
        Err(LogError::Open {
            path: path.to_path_buf(),
            reason:
                "this trainer was built without rerun (cargo build -p trainer --features rerun)"
                    .into(),
        })
    }
}

/// Flies the benchmark like [`crate::eval::fly`] and logs every step.
#[cfg(feature = "rerun")]
pub fn fly_logged(
    log: &mut Log,
    policy: &mut dyn Policy,
    sim: &SimConfig,
    targets: &[Target],
    settings: &EvalSettings,
) -> FlightReport {
    use recording::WaypointStatus;

    /// Targets shown ahead of the current one (a whole set would hide the flight).
    const TARGETS_AHEAD: usize = 2;

    let log_targets = |log: &Log, time_secs: f64, hits: usize| {
        let shown: Vec<_> = targets
            .iter()
            .enumerate()
            .take(hits + 1 + TARGETS_AHEAD)
            .map(|(i, t)| {
                let status = match i.cmp(&hits) {
                    std::cmp::Ordering::Less => WaypointStatus::Reached,
                    std::cmp::Ordering::Equal => WaypointStatus::Current,
                    std::cmp::Ordering::Greater => WaypointStatus::Ahead,
                };
                (*t, 0.1, status)
            })
            .collect();
        log.waypoints(time_secs, &shown);
    };
    log.policy(0.0, &format!("Policy {}", policy.name()));
    log_targets(log, 0.0, 0);
    let dt = sim.model.dt_secs;
    let mut hits_logged = 0;
    let report = crate::eval::fly_observed(policy, sim, targets, settings, |record| {
        let time_secs = (record.index + 1) as f64 * dt;
        log.step(time_secs, &record.state, record.thrusts, record.target);
        if record.hits != hits_logged {
            hits_logged = record.hits;
            log_targets(log, time_secs, record.hits);
            log.event(
                time_secs,
                "INFO",
                &format!("target {} hit", record.hits - 1),
            );
        }
    });
    log.event(
        report.duration_secs,
        "INFO",
        &format!(
            "{} hits, {:.2} s off screen",
            report.hits, report.out_of_bounds_secs
        ),
    );
    report
}

#[cfg(not(feature = "rerun"))]
pub fn fly_logged(
    log: &mut Log,
    _policy: &mut dyn Policy,
    _sim: &SimConfig,
    _targets: &[Target],
    _settings: &EvalSettings,
) -> FlightReport {
    match *log {}
}

/// Logs a learning curve (`curve/hits`, `curve/reward`, `curve/exploration`) on the
/// `iteration` timeline.
#[cfg(feature = "rerun")]
pub fn log_curve(log: &Log, points: &[CurvePoint]) {
    let stream = log.stream();
    for p in points {
        stream.set_time_sequence("iteration", p.iteration as i64);
        for (path, value) in [
            ("curve/hits", p.mean_hits),
            ("curve/reward", p.mean_reward),
            ("curve/exploration", p.exploration),
        ] {
            recording::log_quietly(stream.log(path, &rerun::Scalars::single(value)));
        }
    }
}

#[cfg(not(feature = "rerun"))]
pub fn log_curve(log: &Log, _points: &[CurvePoint]) {
    match *log {}
}
