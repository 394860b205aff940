//! The autopilot's state and how it reacts to a sim state, a GCS frame and the clock. It owns
//! the parts (commander, mission link, telemetry, GCS links, policy watch, recorder), the
//! vehicle state, the mission run and the policy; its fields are its own, and the event loop
//! (`service/mod.rs`) reaches them through the methods here. Sans-IO: sockets stay there.
//!
//! - `sim_state`: a state from the sim: the mission's progress and the policy's answer.
//! - `gcs_frame`: what a GCS frame does (HEARTBEAT, commands, SET_MODE, parameters, missions).
//! - `command_handlers`: COMMAND_LONG / COMMAND_INT.
//! - `modes`: starting, pausing and holding a mission, returning, going to a point.
//! - `clock`: what the wall clock does (streams, the policy file, failsafes, retries).
//! - `mission`: the mission link's outputs applied ([`MissionHost`]).

mod clock;
mod command_handlers;
mod gcs_frame;
mod mission;
mod modes;
mod sim_state;

use std::net::SocketAddr;
use std::time::Instant;

use mavlink::dialects::common::MavSeverity;
use policy::Policy;
use sitl_link::{DecodeStats, MavMessage};
use vehicle_sim::{State, Target, Thrusts};

use super::commander::Commander;
use super::config::AutopilotConfig;
use super::gcs::{Dest, GcsLinks};
use super::mission_link::{self, MissionLink, MissionOutput};
use super::policy_watch::PolicyWatch;
use super::recorder::{Level, Recorder, WaypointStatus};
use super::state_dir::StateDir;
use super::telemetry::{Snapshot, Streams};
use super::{COMPONENT_ID, Options, ServiceReport};
use crate::mission::{MissionRun, RunState};

pub(super) struct Autopilot {
    config: AutopilotConfig,
    system_id: u8,
    policy: Box<dyn Policy>,
    run: MissionRun,
    mission_link: MissionLink,
    commander: Commander,
    streams: Streams,
    gcs: GcsLinks,
    /// Where to hold when a mission is paused.
    hold_point: Target,
    /// Where to fly instead of the mission's target: home in AUTO.RTL, the point of a
    /// DO_REPOSITION. Cleared by a mission start.
    goto: Option<Target>,
    state: State,
    sim_time_usec: Option<u64>,
    /// The last command sent to the sim and the sim time it answered.
    last_actuator: Option<(u64, Thrusts)>,
    sim_decode: DecodeStats,
    started: Instant,
    recorder: Box<dyn Recorder>,
    watch: Option<PolicyWatch>,
    /// Where parameters and the mission are kept across restarts.
    state_dir: Option<StateDir>,
    report: ServiceReport,
    /// A mission was started and the policy reset: the next state it acts on is logged, so the
    /// flight can be replayed offline (`trainer eval --start-state`).
    log_mission_start: bool,
    /// The sim's ground truth for the state in hand, when a disturbed sim sends it: logged
    /// and recorded, never flown on.
    ground_truth: Option<sitl_link::GroundTruth>,
    /// With noisy sensors (`config.sensors`), the filter between the sim's readings and
    /// everything that uses the state; started at the first reading.
    estimator: Option<vehicle_sim::estimator::Estimator>,
}

fn level(severity: MavSeverity) -> Level {
    match severity {
        MavSeverity::MAV_SEVERITY_EMERGENCY
        | MavSeverity::MAV_SEVERITY_ALERT
        | MavSeverity::MAV_SEVERITY_ERROR
        | MavSeverity::MAV_SEVERITY_CRITICAL => Level::Error,
        MavSeverity::MAV_SEVERITY_WARNING => Level::Warn,
        _ => Level::Info,
    }
}

impl Autopilot {
    pub fn new(
        mut config: AutopilotConfig,
        options: Options,
        policy: Box<dyn Policy>,
        default_peers: Vec<Option<SocketAddr>>,
        now: Instant,
    ) -> Self {
        let loaded = options
            .state_dir
            .as_ref()
            .map(|state_dir| state_dir.load(&mut config))
            .unwrap_or_default();
        let timings = config.link;
        let system_id = config.mavlink.system_id;
        let ms = std::time::Duration::from_millis;
        let mut autopilot = Autopilot {
            commander: Commander::new(ms(timings.sim_lost_ms), now),
            streams: Streams::new(
                ms(timings.telemetry_interval_ms),
                ms(timings.status_interval_ms),
                now,
            ),
            gcs: GcsLinks::new(default_peers, system_id, COMPONENT_ID, options.signing),
            mission_link: MissionLink::new(config.home, config.geofence),
            config,
            system_id,
            policy,
            run: MissionRun::default(),
            hold_point: Target::ORIGIN,
            goto: None,
            state: State::START,
            sim_time_usec: None,
            last_actuator: None,
            sim_decode: DecodeStats::default(),
            started: now,
            recorder: options.recorder,
            watch: options.policy_path.map(|path| PolicyWatch::new(path, now)),
            state_dir: options.state_dir,
            report: ServiceReport::default(),
            log_mission_start: false,
            ground_truth: None,
            estimator: None,
        };
        let name = format!("Policy {}", autopilot.policy.name());
        autopilot.recorder.policy(0.0, &name);
        autopilot.restored(loaded);
        autopilot
    }

    /// Announces what the state directory gave back, and flies nothing of it yet: a restored
    /// mission waits for its start.
    fn restored(&mut self, loaded: super::state_dir::Loaded) {
        for refusal in &loaded.refusals {
            self.status(MavSeverity::MAV_SEVERITY_ERROR, refusal);
        }
        let Some(state_dir) = &self.state_dir else {
            return;
        };
        let dir = state_dir.path().display().to_string();
        if !loaded.params.is_empty() {
            let names = loaded.params.join(", ");
            tracing::info!("parameters from {dir} (over --config): {names}");
        }
        if let Some(mission) = loaded.mission {
            let text = format!("Mission of {} items restored from {dir}", mission.len());
            self.run.replace(mission);
            self.status(MavSeverity::MAV_SEVERITY_INFO, &text);
        }
    }

    /// The policy flying now.
    pub fn policy_name(&self) -> &str {
        self.policy.name()
    }

    /// The GCS links, for the event loop to feed received datagrams and drain the outbox.
    pub fn gcs_mut(&mut self) -> &mut GcsLinks {
        &mut self.gcs
    }

    /// Counts a datagram that could not be sent.
    pub fn count_send_error(&mut self) {
        self.report.send_errors += 1;
    }

    /// The run's counters and where it ended.
    pub fn finish(&self) -> ServiceReport {
        let mut report = self.report.clone();
        report.final_state = self.state;
        report.sim_time_usec = self.sim_time_usec.unwrap_or(0);
        report.sim_decode = self.sim_decode;
        report.gcs_decode = self.gcs.decode;
        report.signing_refused = self.gcs.signing_refused;
        report
    }

    fn time_secs(&self) -> f64 {
        self.sim_time_usec.unwrap_or(0) as f64 / 1e6
    }

    fn now_ms(&self, now: Instant) -> u64 {
        now.duration_since(self.started).as_millis() as u64
    }

    /// What telemetry describes right now.
    pub fn snapshot(&self) -> Snapshot<'_> {
        Snapshot {
            state: &self.state,
            sim_time_usec: self.sim_time_usec.unwrap_or(0),
            mode: self.commander.mode(),
            armed: self.commander.armed(),
            run: &self.run,
            home: &self.config.home,
            geofence: &self.config.geofence,
            errors_comm: self.gcs.decode.errors() + self.sim_decode.errors(),
        }
    }

    /// The HEARTBEAT of the 1 Hz tick, queued for every GCS; returned for the sim too, which
    /// answers it with its state (how a flight starts, and restarts).
    pub fn heartbeat(&mut self) -> MavMessage {
        let beat = self.snapshot().heartbeat();
        self.gcs.push(Dest::All, beat.clone());
        beat
    }

    /// A STATUSTEXT to every GCS, the log and the recording.
    pub fn status(&mut self, severity: MavSeverity, text: &str) {
        let level = level(severity);
        match level {
            Level::Error | Level::Warn => tracing::warn!("{text}"),
            Level::Info => tracing::info!("{text}"),
        }
        let time_secs = self.time_secs();
        self.recorder.event(time_secs, level, text);
        self.gcs.status(severity, text);
    }

    fn push_mission_current(&mut self) {
        let message = self.snapshot().mission_current();
        self.gcs.push(Dest::All, message);
    }

    /// A position stamped with the current sim time: sent before every mission event, so a
    /// client knows exactly when it happened.
    fn push_position(&mut self) {
        for message in self.snapshot().position() {
            self.gcs.push(Dest::All, message);
        }
    }

    fn target(&self) -> Target {
        self.goto
            .unwrap_or_else(|| self.run.target(self.hold_point))
    }

    /// What a policy with look-ahead sees after the target: the mission's next waypoints
    /// (then the hold point), as many as `trainer eval` feeds by default; nothing while going
    /// to a commanded point.
    fn upcoming(&self) -> policy::observation::Upcoming {
        if self.goto.is_some() {
            return policy::observation::Upcoming::NONE;
        }
        self.run.upcoming(policy::MAX_LOOK_AHEAD)
    }

    fn here(&self) -> Target {
        Target::new(self.state.x_m, self.state.y_m)
    }

    /// Records the mission's waypoints, coloured by where the run stands.
    fn record_waypoints(&mut self) {
        let default_radius_m = self.config.mission.default_acceptance_radius_m;
        let complete = self.run.state == RunState::Complete;
        let current = self.run.current;
        let points: Vec<_> = self
            .run
            .mission
            .items
            .iter()
            .enumerate()
            .filter_map(|(i, item)| {
                let w = item.waypoint?;
                let status = if complete || i < current {
                    WaypointStatus::Reached
                } else if i == current {
                    WaypointStatus::Current
                } else {
                    WaypointStatus::Ahead
                };
                Some((w.target, w.radius_m(default_radius_m), status))
            })
            .collect();
        let time_secs = self.time_secs();
        self.recorder.waypoints(time_secs, &points);
    }

    /// Keeps the parameters (after a PARAM_SET) in the state directory, if there is one.
    fn save_params(&mut self) {
        let warning = self
            .state_dir
            .as_ref()
            .and_then(|dir| dir.keep_params(&self.config));
        if let Some(warning) = warning {
            self.status(MavSeverity::MAV_SEVERITY_WARNING, &warning);
        }
    }

    /// Keeps the mission (after a commit or a clear) in the state directory, if there is one.
    fn save_mission(&mut self) {
        let warning = self
            .state_dir
            .as_ref()
            .and_then(|dir| dir.keep_mission(&self.run.mission));
        if let Some(warning) = warning {
            self.status(MavSeverity::MAV_SEVERITY_WARNING, &warning);
        }
    }

    /// Applies what the mission link decided.
    fn apply_mission(&mut self, outputs: Vec<MissionOutput>) {
        mission_link::apply(outputs, self);
    }
}

/// What the tests of the parts read of the autopilot.
#[cfg(test)]
impl Autopilot {
    pub fn config(&self) -> &AutopilotConfig {
        &self.config
    }

    pub fn run(&self) -> &MissionRun {
        &self.run
    }
}
