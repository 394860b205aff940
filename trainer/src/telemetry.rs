//! The trainer's rerun output: a benchmark flight and learning curves, on request.

use autopilot::Policy;
use autopilot::rerun_log::{FlightLog, WaypointStatus};
use vehicle_sim::{SimConfig, Target};

use crate::curve::CurvePoint;
use crate::eval::{EvalSettings, FlightReport, fly_observed};

/// Targets shown ahead of the current one (a whole set would hide the flight).
const TARGETS_AHEAD: usize = 2;

fn log_targets(log: &FlightLog, time_secs: f64, targets: &[Target], hits: usize) {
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
}

/// Flies the benchmark like [`crate::eval::fly`] and logs every step.
pub fn fly_logged(
    log: &mut FlightLog,
    policy: &mut dyn Policy,
    sim: &SimConfig,
    targets: &[Target],
    settings: &EvalSettings,
) -> FlightReport {
    log.policy(0.0, &format!("Policy {}", policy.name()));
    log_targets(log, 0.0, targets, 0);
    let dt = sim.model.dt_secs;
    let mut hits_logged = 0;
    let report = fly_observed(policy, sim, targets, settings, |record| {
        let time_secs = (record.index + 1) as f64 * dt;
        log.step(time_secs, &record.state, record.thrusts, record.target);
        if record.hits != hits_logged {
            hits_logged = record.hits;
            log_targets(log, time_secs, targets, record.hits);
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

/// Logs a learning curve on the `iteration` timeline.
pub fn log_curve(log: &FlightLog, points: &[CurvePoint]) {
    for p in points {
        log.curve_point(p.iteration, p.mean_hits, p.mean_reward, p.exploration);
    }
}
