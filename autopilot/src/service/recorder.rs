//! Where the service records a flight: a [`Recorder`] (a rerun recording with the `rerun`
//! feature, a ULog, several of them, or [`NoRecorder`]), so the flight logic has no feature
//! switches.

use vehicle_sim::{State, Target, Thrusts};

use crate::ulog::{LogLevel, MissionResult, UlogWriter};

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
    /// A disturbed sim's ground truth beside the step: the true state and the wind, m/s.
    fn truth(&mut self, _time_secs: f64, _state: &State, _wind_mps: [f64; 2]) {}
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

    fn truth(&mut self, time_secs: f64, state: &State, wind_mps: [f64; 2]) {
        recording::FlightLog::truth(self, time_secs, state, wind_mps);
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

/// Several recorders fed alike (a rerun recording and a ULog, say).
#[allow(missing_debug_implementations, reason = "recorders are trait objects")]
pub struct Recorders(pub Vec<Box<dyn Recorder>>);

impl Recorder for Recorders {
    fn step(&mut self, time_secs: f64, state: &State, thrusts: Thrusts, target: Target) {
        for recorder in &mut self.0 {
            recorder.step(time_secs, state, thrusts, target);
        }
    }

    fn truth(&mut self, time_secs: f64, state: &State, wind_mps: [f64; 2]) {
        for recorder in &mut self.0 {
            recorder.truth(time_secs, state, wind_mps);
        }
    }

    fn waypoints(&mut self, time_secs: f64, waypoints: &[(Target, f64, WaypointStatus)]) {
        for recorder in &mut self.0 {
            recorder.waypoints(time_secs, waypoints);
        }
    }

    fn event(&mut self, time_secs: f64, level: Level, text: &str) {
        for recorder in &mut self.0 {
            recorder.event(time_secs, level, text);
        }
    }

    fn policy(&mut self, time_secs: f64, description: &str) {
        for recorder in &mut self.0 {
            recorder.policy(time_secs, description);
        }
    }
}

/// A ULog of the flight (`--ulog`): written as it goes, flushed when dropped (the service
/// drops its recorder when it stops, on SIGINT and SIGTERM too). A write that fails is logged
/// once and ends the log; the flight goes on.
#[derive(Debug)]
pub struct UlogRecorder<W: std::io::Write> {
    writer: Option<UlogWriter<W>>,
}

impl<W: std::io::Write> UlogRecorder<W> {
    pub fn new(writer: UlogWriter<W>) -> Self {
        Self {
            writer: Some(writer),
        }
    }

    fn write(&mut self, write: impl FnOnce(&mut UlogWriter<W>) -> std::io::Result<()>) {
        if let Some(writer) = self.writer.as_mut()
            && let Err(error) = write(writer)
        {
            tracing::error!(%error, "ULog write failed; the rest of the flight is not logged");
            self.writer = None;
        }
    }
}

impl<W: std::io::Write> Drop for UlogRecorder<W> {
    fn drop(&mut self) {
        self.write(UlogWriter::flush);
    }
}

impl<W: std::io::Write + Send> Recorder for UlogRecorder<W> {
    fn step(&mut self, time_secs: f64, state: &State, thrusts: Thrusts, target: Target) {
        self.write(|w| w.step(time_secs, state, thrusts, target));
    }

    fn waypoints(&mut self, time_secs: f64, waypoints: &[(Target, f64, WaypointStatus)]) {
        let status = |i: usize| waypoints[i].2;
        let mut reached = (0..waypoints.len()).filter(|&i| status(i) == WaypointStatus::Reached);
        let result = MissionResult {
            seq_reached: reached.next_back().map_or(-1, |i| i as i32),
            seq_current: (0..waypoints.len())
                .find(|&i| status(i) == WaypointStatus::Current)
                .unwrap_or(waypoints.len()) as u16,
            seq_total: waypoints.len() as u16,
            finished: !waypoints.is_empty()
                && waypoints.iter().all(|w| w.2 == WaypointStatus::Reached),
        };
        self.write(|w| w.mission(time_secs, result));
    }

    fn event(&mut self, time_secs: f64, level: Level, text: &str) {
        let level = match level {
            Level::Info => LogLevel::Info,
            Level::Warn => LogLevel::Warning,
            Level::Error => LogLevel::Error,
        };
        self.write(|w| w.log(time_secs, level, text));
    }

    fn policy(&mut self, time_secs: f64, description: &str) {
        self.write(|w| w.log(time_secs, LogLevel::Info, &format!("policy: {description}")));
    }
}
