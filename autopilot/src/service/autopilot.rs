//! The autopilot's state and how it reacts to a sim state, a GCS frame and the clock. It wires
//! the parts (commander, mission link, telemetry, GCS links, policy watch, recorder) and owns
//! the vehicle state, the mission run and the policy. Sans-IO: sockets stay in `mod.rs`.

use std::time::Instant;

use mavlink::Message;
use mavlink::dialects::common::{MISSION_ITEM_REACHED_DATA, MavResult, MavSeverity};
use policy::{Observation, Policy};
use sitl_link::{DecodeStats, Frame, MavMessage};
use vehicle_sim::{State, Target, Thrusts};

use super::commander::{Commander, FailsafeEvent, FlightMode};
use super::config::{AutopilotConfig, GcsLostAction};
use super::gcs::{Dest, GcsLinks};
use super::mission_link::{MissionLink, MissionOutput};
use super::policy_watch::{PolicyChange, PolicyWatch};
use super::recorder::{Level, Recorder, WaypointStatus};
use super::telemetry::{Snapshot, Streams};
use super::{COMPONENT_ID, Options, ServiceReport};
use crate::mission::{MissionRun, Peer, RunEvent, RunState};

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
    pub state: State,
    pub sim_time_usec: Option<u64>,
    /// The last command sent to the sim and the sim time it answered.
    pub last_actuator: Option<(u64, Thrusts)>,
    pub sim_decode: DecodeStats,
    started: Instant,
    recorder: Box<dyn Recorder>,
    watch: Option<PolicyWatch>,
    pub report: ServiceReport,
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
        config: AutopilotConfig,
        options: Options,
        policy: Box<dyn Policy>,
        default_peers: Vec<Option<std::net::SocketAddr>>,
        now: Instant,
    ) -> Self {
        let timings = config.link;
        let ms = std::time::Duration::from_millis;
        let mut autopilot = Autopilot {
            commander: Commander::new(config.failsafe, ms(timings.sim_lost_ms), now),
            streams: Streams::new(
                ms(timings.telemetry_interval_ms),
                ms(timings.status_interval_ms),
                now,
            ),
            gcs: GcsLinks::new(
                default_peers,
                options.system_id,
                COMPONENT_ID,
                options.signing,
            ),
            mission_link: MissionLink::new(config.home, config.geofence),
            config,
            system_id: options.system_id,
            policy,
            run: MissionRun::default(),
            hold_point: Target::ORIGIN,
            state: State::START,
            sim_time_usec: None,
            last_actuator: None,
            sim_decode: DecodeStats::default(),
            started: now,
            recorder: options.recorder,
            watch: options.policy_path.map(|path| PolicyWatch::new(path, now)),
            report: ServiceReport::default(),
        };
        let name = format!("Policy {}", autopilot.policy.name());
        autopilot.recorder.policy(0.0, &name);
        autopilot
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
            mode: self.commander.mode,
            armed: self.commander.armed,
            run: &self.run,
            home: &self.config.home,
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
        self.run.target(self.hold_point)
    }

    /// Records the mission's waypoints, coloured by where the run stands.
    fn record_waypoints(&mut self) {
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
                Some((w.target, w.acceptance_radius_m, status))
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
        let events = self.run.update(&state, time_secs);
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
            self.policy.act(&Observation { state, target })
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

    // --- GCS frames ------------------------------------------------------------------------

    fn addressed_to_us(&self, message: &MavMessage) -> bool {
        let system_ok = message
            .target_system_id()
            .is_none_or(|s| s == 0 || s == self.system_id);
        let component_ok = message
            .target_component_id()
            .is_none_or(|c| c == 0 || c == COMPONENT_ID);
        system_ok && component_ok
    }

    /// One frame from GCS link `link` (already through signing).
    pub fn on_gcs_frame(&mut self, link: usize, frame: Frame, now: Instant) {
        if !self.addressed_to_us(&frame.message) {
            return;
        }
        let peer = Peer {
            system_id: frame.header.system_id as u8,
            component_id: frame.header.component_id,
        };
        match &frame.message {
            MavMessage::HEARTBEAT(_) => {
                if let Some(event) = self.commander.on_gcs_heartbeat(now) {
                    self.announce(event);
                }
            }
            MavMessage::COMMAND_LONG(c) => {
                let params = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                let result = self.on_command(link, c.command, params, now);
                self.ack_command(link, peer, c.command, result);
            }
            MavMessage::COMMAND_INT(c) => {
                let params = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                let result = self.on_command(link, c.command, params, now);
                self.ack_command(link, peer, c.command, result);
            }
            message => {
                let now_ms = self.now_ms(now);
                if let Some(out) = self
                    .mission_link
                    .handle(link, peer, message, &self.run, now_ms)
                {
                    self.apply_mission(out);
                }
            }
        }
    }

    pub fn apply_mission(&mut self, out: Vec<MissionOutput>) {
        for output in out {
            match output {
                MissionOutput::Send(dest, message) => self.gcs.push(dest, message),
                MissionOutput::Status(severity, text) => self.status(severity, &text),
                MissionOutput::Commit(mission) => {
                    self.run.replace(mission);
                    self.record_waypoints();
                    if self.run.state == RunState::NoMission
                        && self.commander.mode == FlightMode::Mission
                    {
                        self.commander.mode = FlightMode::Hold;
                    }
                    self.push_mission_current();
                }
                MissionOutput::Cleared => {
                    self.run.replace(crate::mission::Mission::default());
                    self.push_mission_current();
                }
                MissionOutput::SetCurrent(seq) => {
                    self.set_current(seq);
                }
            }
        }
    }

    pub fn set_current(&mut self, seq: u16) -> bool {
        let ok = self.run.set_current(usize::from(seq));
        self.record_waypoints();
        if ok {
            self.status(
                MavSeverity::MAV_SEVERITY_INFO,
                &format!("Current mission item set to {seq}"),
            );
        } else {
            let len = self.run.mission.len();
            self.status(
                MavSeverity::MAV_SEVERITY_ERROR,
                &format!("Set current {seq} refused: mission has {len} items"),
            );
        }
        self.push_mission_current();
        ok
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
            self.hold_point = Target::new(self.state.x_m, self.state.y_m);
            self.run.pause();
        }
        self.commander.mode = mode;
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn announce(&mut self, event: FailsafeEvent) {
        if event == FailsafeEvent::GcsLost(GcsLostAction::Hold) {
            self.hold(FlightMode::Hold);
        }
        let (severity, text) = event.announcement();
        self.status(severity, text);
        if event == FailsafeEvent::GcsLost(GcsLostAction::Hold) {
            self.push_mission_current();
        }
    }

    // --- the clock -------------------------------------------------------------------------

    /// Everything due on the wall clock: streams, the policy file, failsafes, the bad-frame
    /// log line, upload retries.
    pub fn tick(&mut self, now: Instant) {
        for id in self.streams.due(now) {
            if let Some(message) = self.snapshot().message(id) {
                self.gcs.push(Dest::All, message);
            }
        }
        self.poll_policy(now);
        for event in self.commander.check(now) {
            self.announce(event);
        }
        self.gcs.log_bad_frames(self.sim_decode, now);
        let out = self.mission_link.on_tick(self.now_ms(now));
        self.apply_mission(out);
    }

    fn poll_policy(&mut self, now: Instant) {
        let Some(watch) = self.watch.as_mut() else {
            return;
        };
        let Some(change) = watch.poll(now) else {
            return;
        };
        let name = watch.file_name();
        match change {
            PolicyChange::Gone => {
                let text = format!(
                    "Policy file {name} is gone; still flying {}",
                    self.policy.name()
                );
                self.status(MavSeverity::MAV_SEVERITY_WARNING, &text);
            }
            PolicyChange::Loaded(policy) => {
                self.policy = policy;
                self.report.policy_swaps += 1;
                let text = format!("Policy now {} from {name}", self.policy.name());
                let time_secs = self.time_secs();
                self.recorder.policy(time_secs, &text);
                self.status(MavSeverity::MAV_SEVERITY_NOTICE, &text);
            }
            PolicyChange::Refused(reason) => {
                self.report.policy_refusals += 1;
                let text = format!(
                    "Policy file {name} refused, still flying {}: {reason}",
                    self.policy.name()
                );
                self.status(MavSeverity::MAV_SEVERITY_ERROR, &text);
            }
        }
    }
}

#[cfg(test)]
#[allow(
    deprecated,
    reason = "clients still send MISSION_SET_CURRENT and frame 6"
)]
mod tests {
    use mavlink::dialects::common::{
        COMMAND_LONG_DATA, MISSION_CLEAR_ALL_DATA, MISSION_REQUEST_INT_DATA,
        MISSION_REQUEST_LIST_DATA, MISSION_SET_CURRENT_DATA, MavFrame,
    };
    use proptest::prelude::*;

    use mavlink::dialects::common::{MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MavCmd};
    use mavlink::{MavHeader, MavlinkVersion};

    use super::*;

    const COMMANDS: [MavCmd; 9] = [
        MavCmd::MAV_CMD_MISSION_START,
        MavCmd::MAV_CMD_DO_SET_MODE,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
        MavCmd::MAV_CMD_GET_HOME_POSITION,
        MavCmd::MAV_CMD_NAV_LAND,
        MavCmd::MAV_CMD_DO_FLIGHTTERMINATION,
    ];
    const FRAMES: [MavFrame; 5] = [
        MavFrame::MAV_FRAME_LOCAL_NED,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        MavFrame::MAV_FRAME_GLOBAL,
        MavFrame::MAV_FRAME_BODY_FRD,
    ];

    fn frame(message: MavMessage) -> Frame {
        Frame {
            header: MavHeader {
                system_id: 255,
                component_id: 190,
                sequence: 0,
            },
            version: MavlinkVersion::V2,
            message,
            signed: false,
            signed_bytes: None,
        }
    }

    /// One random input: (kind, small integer, big integer, four floats).
    type Event = (u8, u16, i32, [f32; 4]);

    fn event() -> impl Strategy<Value = Event> {
        (
            0u8..8,
            0u16..1200,
            any::<i32>(),
            [any::<f32>(), any::<f32>(), any::<f32>(), any::<f32>()],
        )
    }

    fn apply(autopilot: &mut Autopilot, (kind, small, big, f): Event, step: u64) {
        let message = match kind {
            0 => MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                command: COMMANDS[usize::from(small) % COMMANDS.len()],
                param1: f[0],
                param2: f[1],
                param3: f[2],
                param4: f[3],
                target_system: 1,
                target_component: 1,
                ..Default::default()
            }),
            1 => MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count: small % 1100,
                target_system: 1,
                target_component: 1,
                ..Default::default()
            }),
            2 => MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                seq: small % 8,
                command: if big % 5 == 0 {
                    MavCmd::MAV_CMD_DO_CHANGE_SPEED
                } else {
                    MavCmd::MAV_CMD_NAV_WAYPOINT
                },
                frame: FRAMES[usize::from(small) % FRAMES.len()],
                x: big % 20_000,
                y: (big / 7) % 3,
                z: f[0],
                param1: f[1],
                param2: f[2],
                target_system: 1,
                target_component: 1,
                ..Default::default()
            }),
            3 => MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                ..Default::default()
            }),
            4 => MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq: small % 12,
                target_system: 1,
                target_component: 1,
                ..Default::default()
            }),
            5 => MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
                target_system: 1,
                target_component: 1,
                ..Default::default()
            }),
            6 => MavMessage::MISSION_SET_CURRENT(MISSION_SET_CURRENT_DATA {
                seq: small % 12,
                target_system: 1,
                target_component: 1,
            }),
            _ => {
                let state = State {
                    x_m: f64::from(f[0]),
                    y_m: f64::from(f[1]),
                    velocity_x_mps: f64::from(f[2]),
                    velocity_y_mps: f64::from(f[3]),
                    pitch_rad: f64::from(small) / 100.0,
                    pitch_velocity_radps: 0.0,
                };
                let _ = autopilot.on_sim_state(step * 10_000, state, true, Instant::now());
                return;
            }
        };
        autopilot.on_gcs_frame(0, frame(message), Instant::now());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// Any sequence of commands, mission traffic and sim states: no panic, every message
        /// we would send encodes, and the stored mission is always whole and valid.
        #[test]
        fn random_gcs_and_sim_traffic_keeps_the_autopilot_consistent(
            events in proptest::collection::vec(event(), 0..80),
        ) {
            let policy = Box::new(policy::Heuristic::default());
            let mut autopilot = Autopilot::new(AutopilotConfig::default(), Options::default(), policy, vec![Some("127.0.0.1:14550".parse().unwrap())], Instant::now());
            let fence = autopilot.config.geofence;
            for (step, event) in events.into_iter().enumerate() {
                apply(&mut autopilot, event, step as u64 + 1);
                for datagram in autopilot.gcs.drain(0.0) {
                    prop_assert!(!datagram.bytes.is_empty());
                    prop_assert!(datagram.to.len() <= 1);
                }
                let mission = &autopilot.run.mission;
                prop_assert!(mission.is_empty() || autopilot.run.current < mission.len());
                for (i, item) in mission.items.iter().enumerate() {
                    prop_assert_eq!(usize::from(item.item.seq), i);
                    if let Some(w) = item.waypoint {
                        prop_assert!(fence.contains(w.target.x_m, w.target.y_m));
                    }
                }
            }
        }
    }
}
