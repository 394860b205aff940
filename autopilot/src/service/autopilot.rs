//! The autopilot's state and how it reacts to a sim state, a GCS frame and the clock. It wires
//! the parts (commander, mission link, telemetry, GCS links, policy watch, recorder) and owns
//! the vehicle state, the mission run and the policy. Sans-IO: sockets stay in `mod.rs`.

use std::time::Instant;

use mavlink::dialects::common::{MISSION_ITEM_REACHED_DATA, MavResult, MavSeverity};
use policy::{Observation, Policy};
use sitl_link::{DecodeStats, MavMessage};
use vehicle_sim::{State, Target, Thrusts};

use super::commander::{Commander, FlightMode, ModeRequest};
use super::config::AutopilotConfig;
use super::gcs::{Dest, GcsLinks};
use super::mission_link::MissionLink;
use super::policy_watch::PolicyWatch;
use super::recorder::{Level, Recorder, WaypointStatus};
use super::state::StateDir;
use super::telemetry::{Snapshot, Streams};
use super::{COMPONENT_ID, Options, ServiceReport};
use crate::mission::{MissionRun, RunEvent, RunState};

pub(super) struct Autopilot {
    pub config: AutopilotConfig,
    pub system_id: u8,
    pub policy: Box<dyn Policy>,
    pub run: MissionRun,
    pub mission_link: MissionLink,
    pub commander: Commander,
    pub streams: Streams,
    pub gcs: GcsLinks,
    /// Where to hold when a mission is paused.
    pub hold_point: Target,
    /// Where to fly instead of the mission's target: home in AUTO.RTL, the point of a
    /// DO_REPOSITION. Cleared by a mission start.
    pub goto: Option<Target>,
    pub state: State,
    pub sim_time_usec: Option<u64>,
    /// The last command sent to the sim and the sim time it answered.
    pub last_actuator: Option<(u64, Thrusts)>,
    pub sim_decode: DecodeStats,
    pub(super) started: Instant,
    pub(super) recorder: Box<dyn Recorder>,
    pub(super) watch: Option<PolicyWatch>,
    /// Where parameters and the mission are kept across restarts.
    pub(super) state_dir: Option<StateDir>,
    pub report: ServiceReport,
    /// A mission was started and the policy reset: the next state it acts on is logged, so the
    /// flight can be replayed offline (`trainer eval --start-state`).
    pub(super) log_mission_start: bool,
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
        default_peers: Vec<Option<std::net::SocketAddr>>,
        now: Instant,
    ) -> Self {
        let loaded = options
            .state
            .as_ref()
            .map(|state| state.load(&mut config))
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
            state_dir: options.state,
            report: ServiceReport::default(),
            log_mission_start: false,
        };
        let name = format!("Policy {}", autopilot.policy.name());
        autopilot.recorder.policy(0.0, &name);
        for refusal in &loaded.refusals {
            autopilot.status(MavSeverity::MAV_SEVERITY_ERROR, refusal);
        }
        if let Some(state_dir) = &autopilot.state_dir {
            let dir = state_dir.path().display().to_string();
            if !loaded.params.is_empty() {
                let names = loaded.params.join(", ");
                tracing::info!("parameters from {dir} (over --config): {names}");
            }
            if let Some(mission) = loaded.mission {
                let text = format!("Mission of {} items restored from {dir}", mission.len());
                autopilot.run.replace(mission);
                autopilot.status(MavSeverity::MAV_SEVERITY_INFO, &text);
            }
        }
        autopilot
    }

    pub(super) fn time_secs(&self) -> f64 {
        self.sim_time_usec.unwrap_or(0) as f64 / 1e6
    }

    pub(super) fn now_ms(&self, now: Instant) -> u64 {
        now.duration_since(self.started).as_millis() as u64
    }

    /// What telemetry describes right now.
    pub fn snapshot(&self) -> Snapshot<'_> {
        Snapshot {
            state: &self.state,
            sim_time_usec: self.sim_time_usec.unwrap_or(0),
            mode: self.commander.mode,
            armed: self.commander.armed,
            run: &self.run,
            home: &self.config.home,
            geofence: &self.config.geofence,
            errors_comm: self.gcs.decode.errors() + self.sim_decode.errors(),
        }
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

    pub(super) fn push_mission_current(&mut self) {
        let message = self.snapshot().mission_current();
        self.gcs.push(Dest::All, message);
    }

    /// A position stamped with the current sim time: sent before every mission event, so a
    /// client knows exactly when it happened.
    pub(super) fn push_position(&mut self) {
        for message in self.snapshot().position() {
            self.gcs.push(Dest::All, message);
        }
    }

    pub(super) fn target(&self) -> Target {
        self.goto
            .unwrap_or_else(|| self.run.target(self.hold_point))
    }

    /// What a policy with look-ahead sees after the target: the mission's next waypoints
    /// (then the hold point), as many as `trainer eval` feeds by default; nothing while going
    /// to a commanded point.
    pub(super) fn upcoming(&self) -> policy::observation::Upcoming {
        if self.goto.is_some() {
            return policy::observation::Upcoming::NONE;
        }
        self.run.upcoming(policy::MAX_LOOK_AHEAD)
    }

    fn here(&self) -> Target {
        Target::new(self.state.x_m, self.state.y_m)
    }

    /// Records the mission's waypoints, coloured by where the run stands.
    pub(super) fn record_waypoints(&mut self) {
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

    // --- the sim link ----------------------------------------------------------------------

    /// Takes in a sim state: mission progress always, and with `answer` the policy's command
    /// for it (returned as the actuator message). Unanswered states are ones a newer state
    /// overtook in the socket queue.
    pub fn on_sim_state(
        &mut self,
        time_usec: u64,
        state: State,
        answer: bool,
        now: Instant,
    ) -> Option<MavMessage> {
        if let Some(event) = self.commander.on_sim_state(now) {
            self.announce(event);
        }
        self.report.sim_states += 1;
        match self.sim_time_usec {
            Some(known) if time_usec == known => {
                // A copy (the sim answers heartbeats and stale commands with its state).
                // Answering copies would double the exchange for good; lost messages are
                // recovered by the retry timer instead.
                self.report.duplicate_states += 1;
                return None;
            }
            Some(known) if time_usec < known => {
                self.status(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!(
                        "Sim time went back to {:.2} s (sim restarted?); resyncing",
                        time_usec as f64 / 1e6
                    ),
                );
            }
            _ => {}
        }
        self.sim_time_usec = Some(time_usec);
        self.state = state;
        let time_secs = time_usec as f64 / 1e6;
        let default_radius_m = self.config.mission.default_acceptance_radius_m;
        let events = self.run.update(&state, time_secs, default_radius_m);
        if !events.is_empty() {
            self.record_waypoints();
        }
        for event in events {
            match event {
                RunEvent::Reached(seq) => {
                    self.report.waypoints_reached += 1;
                    self.recorder
                        .event(time_secs, Level::Info, &format!("Reached waypoint {seq}"));
                    self.push_position();
                    self.gcs.push(
                        Dest::All,
                        MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq }),
                    );
                }
                RunEvent::Current(_) => self.push_mission_current(),
                RunEvent::Complete => {
                    self.commander.mode = FlightMode::Hold;
                    self.push_mission_current();
                    self.status(
                        MavSeverity::MAV_SEVERITY_INFO,
                        "Mission complete, holding at the last waypoint",
                    );
                }
            }
        }
        let target = self.target();
        if !answer {
            self.report.overtaken_states += 1;
            let held = self
                .last_actuator
                .map_or(Thrusts::new(0.0, 0.0), |(_, t)| t);
            self.recorder.step(time_secs, &state, held, target);
            return None;
        }
        let thrusts = if self.commander.armed {
            if std::mem::take(&mut self.log_mission_start) {
                // Rust prints an f64 as the shortest text that parses back to it: the offline
                // flight starts from exactly this state.
                let values = state.to_array().map(|v| v.to_string()).join(",");
                tracing::info!(
                    "mission flown from sim time {time_usec} us, state: --start-state {values}"
                );
            }
            let observation = Observation {
                state,
                target,
                upcoming: self.upcoming(),
            };
            let thrusts = self.policy.act(&observation);
            // Off unless asked (RUST_LOG=autopilot::decisions=trace): every decision exactly,
            // to compare with `trainer eval --decisions-csv` line by line.
            tracing::trace!(
                target: "autopilot::decisions",
                "{time_usec},{}",
                observation.decision_text(thrusts)
            );
            thrusts
        } else {
            Thrusts::new(0.0, 0.0)
        };
        self.last_actuator = Some((time_usec, thrusts));
        self.recorder.step(time_secs, &state, thrusts, target);
        Some(sitl_link::actuator_message(
            time_usec,
            [thrusts.left, thrusts.right],
        ))
    }

    pub fn start_mission(&mut self, first: Option<usize>) -> MavResult {
        if !self.run.start(first) {
            self.status(
                MavSeverity::MAV_SEVERITY_ERROR,
                "Mission start refused: no mission uploaded",
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        self.commander.mode = FlightMode::Mission;
        self.goto = None;
        // A mission flies as `trainer eval` flies a benchmark: the policy starts with no
        // memory of the hold before it (the Q-table decides at once, the network's fed-back
        // outputs start from hover), so when the start was sent does not change the flight.
        self.policy.reset();
        self.log_mission_start = true;
        self.record_waypoints();
        self.push_position();
        self.status(
            MavSeverity::MAV_SEVERITY_INFO,
            &format!(
                "Mission started at item {} of {}",
                self.run.current,
                self.run.mission.len()
            ),
        );
        self.push_mission_current();
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Holds where the vehicle is (a running mission pauses there) in `mode`.
    pub fn hold(&mut self, mode: FlightMode) -> MavResult {
        if self.run.state == RunState::Active {
            self.hold_point = self.here();
            self.run.pause();
        }
        if self.goto.is_some() {
            // Leaving a return or a go-to: stop where the vehicle is.
            self.goto = Some(self.here());
        }
        self.commander.mode = mode;
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Flies to `point` (or holds where the vehicle is) in `mode`; a running mission pauses.
    pub fn go_to(&mut self, point: Option<Target>, mode: FlightMode) -> MavResult {
        self.hold(mode);
        self.goto = Some(point.unwrap_or_else(|| self.here()));
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// A mode change, from DO_SET_MODE or SET_MODE; the next HEARTBEAT shows it.
    pub fn set_mode(&mut self, request: ModeRequest) -> MavResult {
        match request {
            ModeRequest::Mission => self.start_mission(None),
            ModeRequest::Hold(mode) => self.hold(mode),
            ModeRequest::Return => {
                self.status(MavSeverity::MAV_SEVERITY_INFO, "Returning home (AUTO.RTL)");
                self.go_to(Some(Target::ORIGIN), FlightMode::Return)
            }
            ModeRequest::Refused { main, sub, reason } => {
                self.status(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Mode {main}.{sub} refused: {reason}"),
                );
                MavResult::MAV_RESULT_UNSUPPORTED
            }
        }
    }
}
