//! Where the service records a flight: a [`Recorder`] (a rerun recording with the `rerun`
//! feature, or [`NoRecorder`]), so the flight logic has no feature switches.

use vehicle_sim::{State, Target, Thrusts};

/// How a waypoint is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaypointStatus {
    Reached,
    Current,
    Ahead,
}

/// How serious an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warn,
    Error,
}

/// Receives the flight as it happens. Every method defaults to doing nothing.
pub trait Recorder: Send {
    /// The state after a step, the thrusts that made it and the target chased.
    fn step(&mut self, _time_secs: f64, _state: &State, _thrusts: Thrusts, _target: Target) {}
    /// The mission's waypoints (target, acceptance radius, status).
    fn waypoints(&mut self, _time_secs: f64, _waypoints: &[(Target, f64, WaypointStatus)]) {}
    /// A mission event or a STATUSTEXT.
    fn event(&mut self, _time_secs: f64, _level: Level, _text: &str) {}
    /// The policy now flying.
    fn policy(&mut self, _time_secs: f64, _description: &str) {}
}

/// Records nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoRecorder;

impl Recorder for NoRecorder {}

#[cfg(feature = "rerun")]
impl Recorder for recording::FlightLog {
    fn step(&mut self, time_secs: f64, state: &State, thrusts: Thrusts, target: Target) {
        recording::FlightLog::step(self, time_secs, state, thrusts, target);
    }

    fn waypoints(&mut self, time_secs: f64, waypoints: &[(Target, f64, WaypointStatus)]) {
        let drawn: Vec<_> = waypoints
            .iter()
            .map(|&(target, radius_m, status)| {
                let status = match status {
                    WaypointStatus::Reached => recording::WaypointStatus::Reached,
                    WaypointStatus::Current => recording::WaypointStatus::Current,
                    WaypointStatus::Ahead => recording::WaypointStatus::Ahead,
                };
                (target, radius_m, status)
            })
            .collect();
        recording::FlightLog::waypoints(self, time_secs, &drawn);
    }

    fn event(&mut self, time_secs: f64, level: Level, text: &str) {
        let level = match level {
            Level::Info => "INFO",
            Level::Warn => "WARN",
            Level::Error => "ERROR",
        };
        recording::FlightLog::event(self, time_secs, level, text);
    }

    fn policy(&mut self, time_secs: f64, description: &str) {
        recording::FlightLog::policy(self, time_secs, description);
    }
}
