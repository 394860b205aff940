//! The autopilot as a MAVLink service: one sim link and any number of GCS links over UDP.
//!
//! One task owns all state (policy, mission, vehicle state) and reacts to: a state from the sim
//! (run the mission and the policy, answer with actuators), a datagram from a GCS (commands,
//! mission protocol), and wall-clock ticks (heartbeat, telemetry, upload retries, link
//! watchdogs). Receiving sockets feed it through a bounded channel.
//!
//! Conventions (DESIGN.md): system 1, component 1, MAVLink 2 out, v1 and v2 in; target 0 is
//! addressed to us; each GCS link answers the peer it last heard from.

#![allow(
    deprecated,
    reason = "clients still send MISSION_ITEM, MISSION_REQUEST, MISSION_SET_CURRENT and old commands"
)]

pub mod config;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use mavlink::dialects::common::{
    ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, COMMAND_ACK_DATA, EXTENDED_SYS_STATE_DATA,
    GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA, HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA,
    MISSION_COUNT_DATA, MISSION_CURRENT_DATA, MISSION_ITEM_INT_DATA, MISSION_ITEM_REACHED_DATA,
    MavAutopilot, MavCmd, MavLandedState, MavMissionResult, MavMissionType, MavModeFlag,
    MavProtocolCapability, MavResult, MavSeverity, MavState, MavSysStatusSensor, MavType,
    MavVtolState, MissionState, STATUSTEXT_DATA, SYS_STATUS_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, Message};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::time::{Instant, MissedTickBehavior, interval};
use vehicle_sim::link::signing::{Check, Signer, SigningKey, Verifier, timestamp_from_unix_secs};
use vehicle_sim::link::{self, DecodeStats, Frame, MavMessage};
use vehicle_sim::{State, Target, Thrusts};

pub use self::config::{AutopilotConfig, Failsafe, GcsLostAction, LinkTimings};
use crate::mission::{self, MissionRun, Peer, RunEvent, RunState, Upload, UploadOutput};
use crate::policy::{Observation, Policy};

/// PX4's main modes and AUTO sub-modes (custom_mode = main << 16 | sub << 24).
pub mod px4 {
    pub const MAIN_POSCTL: u8 = 3;
    pub const MAIN_AUTO: u8 = 4;
    pub const SUB_AUTO_LOITER: u8 = 3;
    pub const SUB_AUTO_MISSION: u8 = 4;

    pub const fn custom_mode(main: u8, sub: u8) -> u32 {
        ((main as u32) << 16) | ((sub as u32) << 24)
    }
}

/// The flight mode, reported in HEARTBEAT in PX4's layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// AUTO.LOITER: hold position (the start mode, and after a mission completes).
    Hold,
    /// AUTO.MISSION: fly the stored mission.
    Mission,
    /// POSCTL: hold position (accepted for clients that switch to it).
    Position,
}

impl FlightMode {
    pub fn custom_mode(self) -> u32 {
        match self {
            FlightMode::Hold => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_AUTO_LOITER),
            FlightMode::Mission => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_AUTO_MISSION),
            FlightMode::Position => px4::custom_mode(px4::MAIN_POSCTL, 0),
        }
    }
}

/// How often the policy file is looked at, and how long it must stay unchanged before it is
/// read (an in-place write is not read half-written).
pub const POLICY_POLL: Duration = Duration::from_millis(250);

/// What identifies one version of a file: length, modification time, inode.
type Fingerprint = (u64, Option<std::time::SystemTime>, u64);

fn fingerprint(path: &std::path::Path) -> Option<Fingerprint> {
    let meta = std::fs::metadata(path).ok()?;
    #[cfg(unix)]
    let inode = std::os::unix::fs::MetadataExt::ino(&meta);
    #[cfg(not(unix))]
    let inode = 0;
    Some((meta.len(), meta.modified().ok(), inode))
}

/// The policy file the autopilot flies and watches for replacement.
#[derive(Debug)]
struct PolicyWatch {
    path: std::path::PathBuf,
    seen: Option<Fingerprint>,
    pending: Option<Option<Fingerprint>>,
    next_poll: Instant,
}

/// Magic param2 of a forced disarm (MAVLink's convention).
pub const FORCE_DISARM: f32 = 21196.0;

/// The sim link: a socket and the simulator's address.
#[derive(Debug)]
pub struct SimLink {
    pub socket: UdpSocket,
    pub address: SocketAddr,
}

/// One GCS link: a socket and, for udpout, where to send before anyone speaks.
#[derive(Debug)]
pub struct GcsLink {
    pub socket: UdpSocket,
    pub default_peer: Option<SocketAddr>,
}

/// Counters of a run, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ServiceReport {
    pub sim_states: u64,
    pub actuator_retries: u64,
    /// States received twice (answered once).
    pub duplicate_states: u64,
    /// States that had a newer one queued behind them when read (real time, autopilot behind):
    /// they advance the mission but get no command; only the newest is answered.
    pub overtaken_states: u64,
    pub sim_decode: DecodeStats,
    pub gcs_decode: DecodeStats,
    pub waypoints_reached: u64,
    pub send_errors: u64,
    /// GCS frames refused by signing: unsigned, wrongly signed, replayed.
    pub signing_refused: u64,
    /// Policy files loaded while flying, and refused.
    pub policy_swaps: u64,
    pub policy_refusals: u64,
    pub final_state: State,
    pub sim_time_usec: u64,
}

#[derive(Debug, Clone, Copy)]
enum Dest {
    All,
    Link(usize),
}

struct Gcs {
    socket: Arc<UdpSocket>,
    peer: Option<SocketAddr>,
}

/// A message streamed at an interval of wall time, changeable with SET_MESSAGE_INTERVAL.
struct Stream {
    id: u32,
    default: Duration,
    interval: Option<Duration>,
    next: Instant,
}

/// Message ids of the fast telemetry and of the status messages.
const TELEMETRY_IDS: [u32; 3] = [30, 32, 33];
const STATUS_IDS: [u32; 4] = [1, 245, 42, 242];
/// Fastest stream SET_MESSAGE_INTERVAL may ask for.
const MIN_STREAM_INTERVAL: Duration = Duration::from_millis(1);

struct Autopilot {
    config: AutopilotConfig,
    system_id: u8,
    policy: Box<dyn Policy>,
    run: MissionRun,
    upload: Upload,
    upload_link: usize,
    mode: FlightMode,
    armed: bool,
    hold_point: Target,
    state: State,
    sim_time_usec: Option<u64>,
    last_actuator: Option<(u64, Thrusts)>,
    last_sim_rx: Instant,
    last_sim_tx: Instant,
    sim_lost: bool,
    started: Instant,
    sequence: u8,
    statustext_id: u16,
    outbox: Vec<(Dest, MavMessage)>,
    streams: Vec<Stream>,
    /// When a GCS last sent a HEARTBEAT, and whether the GCS is counted lost.
    last_gcs_heartbeat: Option<Instant>,
    gcs_lost: bool,
    signer: Option<Signer>,
    verifier: Option<Verifier>,
    last_signing_warning: Option<Instant>,
    /// Bad frames already reported in a log line, and when.
    logged_bad_frames: (u64, Instant),
    #[cfg(feature = "rerun")]
    flight_log: Option<crate::rerun_log::FlightLog>,
    watch: Option<PolicyWatch>,
    report: ServiceReport,
}

fn statustext_chunks(text: &str, id: u16) -> Vec<STATUSTEXT_DATA> {
    let bytes = text.as_bytes();
    if bytes.len() <= 50 {
        return vec![STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_INFO,
            text: text.into(),
            id: 0,
            chunk_seq: 0,
        }];
    }
    // Longer texts go out in 50-byte chunks sharing an id (MAVLink 2 STATUSTEXT chunking).
    bytes
        .chunks(50)
        .enumerate()
        .map(|(i, chunk)| STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_INFO,
            text: String::from_utf8_lossy(chunk).as_ref().into(),
            id,
            chunk_seq: i as u8,
        })
        .collect()
}

impl Autopilot {
    fn now_ms(&self) -> u64 {
        self.started.elapsed().as_millis() as u64
    }

    fn time_secs(&self) -> f64 {
        self.sim_time_usec.unwrap_or(0) as f64 / 1e6
    }

    /// Logs the mission's waypoints, coloured by where the run stands.
    #[cfg(feature = "rerun")]
    fn log_waypoints(&self) {
        let Some(log) = &self.flight_log else { return };
        use crate::rerun_log::WaypointStatus;
        let complete = self.run.state == RunState::Complete;
        let points: Vec<_> = self
            .run
            .mission
            .items
            .iter()
            .enumerate()
            .filter_map(|(i, item)| {
                let w = item.waypoint?;
                let status = if complete || i < self.run.current {
                    WaypointStatus::Reached
                } else if i == self.run.current {
                    WaypointStatus::Current
                } else {
                    WaypointStatus::Ahead
                };
                Some((w.target, w.acceptance_radius_m, status))
            })
            .collect();
        log.waypoints(self.time_secs(), &points);
    }

    #[cfg(not(feature = "rerun"))]
    fn log_waypoints(&self) {}

    fn time_boot_ms(&self) -> u32 {
        // Sim time is the vehicle's boot time: telemetry stamps match the flight, not the wall.
        (self.sim_time_usec.unwrap_or(0) / 1000) as u32
    }

    fn header(&mut self) -> MavHeader {
        self.sequence = self.sequence.wrapping_add(1);
        MavHeader {
            system_id: u32::from(self.system_id),
            component_id: COMPONENT_ID,
            sequence: self.sequence,
        }
    }

    fn status(&mut self, severity: MavSeverity, text: &str) {
        match severity {
            MavSeverity::MAV_SEVERITY_ERROR | MavSeverity::MAV_SEVERITY_WARNING => {
                tracing::warn!("{text}")
            }
            _ => tracing::info!("{text}"),
        }
        #[cfg(feature = "rerun")]
        if let Some(log) = &self.flight_log {
            let level = match severity {
                MavSeverity::MAV_SEVERITY_ERROR | MavSeverity::MAV_SEVERITY_CRITICAL => "ERROR",
                MavSeverity::MAV_SEVERITY_WARNING => "WARN",
                _ => "INFO",
            };
            log.event(self.time_secs(), level, text);
        }
        self.statustext_id = self.statustext_id.wrapping_add(1).max(1);
        for mut chunk in statustext_chunks(text, self.statustext_id) {
            chunk.severity = severity;
            self.outbox.push((Dest::All, MavMessage::STATUSTEXT(chunk)));
        }
    }

    fn target(&self) -> Target {
        self.run.target(self.hold_point)
    }

    // --- telemetry -------------------------------------------------------------------------

    fn heartbeat(&self) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        if self.mode == FlightMode::Mission || self.mode == FlightMode::Hold {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
        }
        if self.armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.mode.custom_mode(),
            // The closest type clients fly as a multicopter; there is no bicopter in MAV_TYPE.
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode,
            system_status: if self.armed {
                MavState::MAV_STATE_ACTIVE
            } else {
                MavState::MAV_STATE_STANDBY
            },
            mavlink_version: 3,
        })
    }

    fn telemetry(&self) -> Vec<MavMessage> {
        let s = &self.state;
        let home = &self.config.home;
        let time_boot_ms = self.time_boot_ms();
        vec![
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms,
                roll: 0.0,
                // Aerospace pitch is -(sim pitch): +sim pitch tilts thrust to North, nose down.
                pitch: -s.pitch_rad as f32,
                yaw: 0.0,
                rollspeed: 0.0,
                pitchspeed: -s.pitch_velocity_radps as f32,
                yawspeed: 0.0,
            }),
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms,
                x: s.x_m as f32,
                y: 0.0,
                z: -s.y_m as f32,
                vx: s.velocity_x_mps as f32,
                vy: 0.0,
                vz: -s.velocity_y_mps as f32,
            }),
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms,
                lat: (home.latitude_deg_at(s.x_m) * 1e7).round() as i32,
                lon: (home.longitude_deg * 1e7).round() as i32,
                alt: ((home.altitude_amsl_m + s.y_m) * 1000.0).round() as i32,
                relative_alt: (s.y_m * 1000.0).round() as i32,
                vx: (s.velocity_x_mps * 100.0).round() as i16,
                vy: 0,
                vz: (-s.velocity_y_mps * 100.0).round() as i16,
                hdg: 0,
            }),
        ]
    }

    fn mission_current(&self) -> MavMessage {
        let state = match self.run.state {
            RunState::NoMission => MissionState::MISSION_STATE_NO_MISSION,
            RunState::NotStarted => MissionState::MISSION_STATE_NOT_STARTED,
            RunState::Active => MissionState::MISSION_STATE_ACTIVE,
            RunState::Paused => MissionState::MISSION_STATE_PAUSED,
            RunState::Complete => MissionState::MISSION_STATE_COMPLETE,
        };
        MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: self.run.current as u16,
            total: self.run.mission.len() as u16,
            mission_state: state,
            mission_mode: if self.mode == FlightMode::Mission {
                1
            } else {
                2
            },
            mission_id: 0,
            fence_id: 0,
            rally_points_id: 0,
        })
    }

    fn home_position(&self) -> MavMessage {
        let home = &self.config.home;
        MavMessage::HOME_POSITION(HOME_POSITION_DATA {
            latitude: (home.latitude_deg * 1e7).round() as i32,
            longitude: (home.longitude_deg * 1e7).round() as i32,
            altitude: (home.altitude_amsl_m * 1000.0).round() as i32,
            q: [1.0, 0.0, 0.0, 0.0],
            time_usec: self.sim_time_usec.unwrap_or(0),
            ..Default::default()
        })
    }

    fn status_messages(&self) -> Vec<MavMessage> {
        let errors = self.report.gcs_decode.errors() + self.report.sim_decode.errors();
        vec![
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: MavSysStatusSensor::empty(),
                onboard_control_sensors_enabled: MavSysStatusSensor::empty(),
                onboard_control_sensors_health: MavSysStatusSensor::empty(),
                voltage_battery: u16::MAX,
                current_battery: -1,
                battery_remaining: -1,
                // Frames refused on any link (bad CRC, truncated, unknown, garbage).
                errors_comm: errors.min(u64::from(u16::MAX)) as u16,
                ..Default::default()
            }),
            MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR,
            }),
            self.mission_current(),
            self.home_position(),
        ]
    }

    /// The current value of a message we can send on request or stream, by id.
    fn message_by_id(&self, id: u32) -> Option<MavMessage> {
        match id {
            0 => Some(self.heartbeat()),
            148 => Some(self.autopilot_version()),
            242 => Some(self.home_position()),
            1 | 245 | 42 => self
                .status_messages()
                .into_iter()
                .find(|m| m.message_id() == id),
            30 | 32 | 33 => self.telemetry().into_iter().find(|m| m.message_id() == id),
            _ => None,
        }
    }

    /// Looks at the watched policy file; loads a new version once it has stayed unchanged for
    /// one poll. A bad file is refused and the running policy stays.
    fn poll_policy(&mut self, now: Instant) {
        let Some(watch) = self.watch.as_mut() else {
            return;
        };
        if now < watch.next_poll {
            return;
        }
        watch.next_poll = now + POLICY_POLL;
        let current = fingerprint(&watch.path);
        if current == watch.seen {
            watch.pending = None;
            return;
        }
        if watch.pending != Some(current) {
            watch.pending = Some(current);
            return;
        }
        watch.pending = None;
        watch.seen = current;
        let path = watch.path.clone();
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        if current.is_none() {
            let text = format!(
                "Policy file {name} is gone; still flying {}",
                self.policy.name()
            );
            self.status(MavSeverity::MAV_SEVERITY_WARNING, &text);
            return;
        }
        let loaded = std::fs::read_to_string(&path)
            .map_err(|e| e.to_string())
            .and_then(|text| crate::PolicyFile::from_json_str(&text).map_err(|e| e.to_string()))
            .and_then(|file| file.to_policy().map_err(|e| e.to_string()));
        match loaded {
            Ok(policy) => {
                self.policy = policy;
                self.report.policy_swaps += 1;
                let text = format!("Policy now {} from {name}", self.policy.name());
                #[cfg(feature = "rerun")]
                if let Some(log) = &self.flight_log {
                    log.policy(self.time_secs(), &text);
                }
                self.status(MavSeverity::MAV_SEVERITY_NOTICE, &text);
            }
            Err(reason) => {
                self.report.policy_refusals += 1;
                let text = format!(
                    "Policy file {name} refused, still flying {}: {reason}",
                    self.policy.name()
                );
                self.status(MavSeverity::MAV_SEVERITY_ERROR, &text);
            }
        }
    }

    /// With signing on, only HEARTBEAT may come unsigned; the rest needs our key and a newer
    /// timestamp than the stream's last. Refusals are counted and logged (at most every 5 s).
    fn signature_accepted(&mut self, frame: &Frame) -> bool {
        let Some(verifier) = self.verifier.as_mut() else {
            return true;
        };
        if matches!(frame.message, MavMessage::HEARTBEAT(_)) {
            return true;
        }
        let check = frame
            .signed_bytes
            .as_deref()
            .map_or(Check::Unsigned, |bytes| verifier.check(bytes));
        if check == Check::Valid {
            return true;
        }
        self.report.signing_refused += 1;
        let now = Instant::now();
        if self
            .last_signing_warning
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(5))
        {
            self.last_signing_warning = Some(now);
            tracing::warn!(
                ?check,
                message = frame.message.message_name(),
                refused = self.report.signing_refused,
                "GCS frame refused by signing"
            );
        }
        false
    }

    /// A log line when frames were refused since the last one (at most every 10 s).
    fn log_bad_frames(&mut self, now: Instant) {
        let (gcs, sim) = (self.report.gcs_decode, self.report.sim_decode);
        let total = gcs.errors() + sim.errors();
        let (logged, at) = self.logged_bad_frames;
        if total == logged || now.duration_since(at) < Duration::from_secs(10) {
            return;
        }
        self.logged_bad_frames = (total, now);
        tracing::warn!(
            gcs_bad_crc = gcs.bad_crc,
            gcs_truncated = gcs.truncated,
            gcs_unknown = gcs.unknown_message,
            gcs_garbage_runs = gcs.garbage_runs,
            sim_bad_frames = sim.errors(),
            "bad frames refused: {} since start",
            total
        );
    }

    /// The GCS-lost failsafe: armed by the first GCS HEARTBEAT, fired once per loss.
    fn check_gcs(&mut self, now: Instant) {
        let Some(last) = self.last_gcs_heartbeat else {
            return;
        };
        let failsafe = self.config.failsafe;
        if self.gcs_lost || now.duration_since(last).as_secs_f64() < failsafe.gcs_lost_secs {
            return;
        }
        self.gcs_lost = true;
        match failsafe.gcs_lost_action {
            GcsLostAction::Continue => {
                self.status(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "GCS lost: continuing the mission",
                );
            }
            GcsLostAction::Hold => {
                self.hold(FlightMode::Hold);
                self.status(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "GCS lost: holding position",
                );
                self.outbox.push((Dest::All, self.mission_current()));
            }
        }
    }

    /// Queues every stream that is due.
    fn stream_due(&mut self, now: Instant) {
        let due: Vec<u32> = self
            .streams
            .iter_mut()
            .filter_map(|stream| {
                let interval = stream.interval?;
                (now >= stream.next).then(|| {
                    stream.next = now + interval;
                    stream.id
                })
            })
            .collect();
        for id in due {
            if let Some(message) = self.message_by_id(id) {
                self.outbox.push((Dest::All, message));
            }
        }
    }

    fn autopilot_version(&self) -> MavMessage {
        let version = env!("CARGO_PKG_VERSION")
            .split('.')
            .map(|p| p.parse::<u32>().unwrap_or(0))
            .chain(std::iter::repeat(0))
            .take(3)
            .fold(0u32, |acc, part| (acc << 8) | (part & 0xFF));
        MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            // MISSION_INT is the one MAVSDK insists on before it uploads anything.
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2,
            uid: 1,
            // major.minor.patch in the top three bytes, 255 = release.
            flight_sw_version: (version << 8) | 0xFF,
            ..Default::default()
        })
    }

    // --- the sim link ----------------------------------------------------------------------

    /// A state from the sim: run the mission, then the policy; returns the actuator message.
    /// Takes in a sim state: mission progress always, and with `answer` the policy's command
    /// for it. Unanswered states are ones a newer state overtook in the socket queue.
    fn on_sim_state(&mut self, time_usec: u64, state: State, answer: bool) -> Option<MavMessage> {
        self.last_sim_rx = Instant::now();
        if self.sim_lost {
            self.sim_lost = false;
            self.status(MavSeverity::MAV_SEVERITY_NOTICE, "Sim link restored");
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
            self.log_waypoints();
        }
        for event in events {
            match event {
                RunEvent::Reached(seq) => {
                    self.report.waypoints_reached += 1;
                    #[cfg(feature = "rerun")]
                    if let Some(log) = &self.flight_log {
                        log.event(time_secs, "INFO", &format!("Reached waypoint {seq}"));
                    }
                    // A position stamped with the hit's sim time, then the event.
                    for message in self.telemetry() {
                        self.outbox.push((Dest::All, message));
                    }
                    self.outbox.push((
                        Dest::All,
                        MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq }),
                    ));
                }
                RunEvent::Current(_) => self.outbox.push((Dest::All, self.mission_current())),
                RunEvent::Complete => {
                    self.mode = FlightMode::Hold;
                    self.outbox.push((Dest::All, self.mission_current()));
                    self.status(
                        MavSeverity::MAV_SEVERITY_INFO,
                        "Mission complete, holding at the last waypoint",
                    );
                }
            }
        }
        if !answer {
            self.report.overtaken_states += 1;
            #[cfg(feature = "rerun")]
            if let Some(log) = self.flight_log.as_mut() {
                let held = self
                    .last_actuator
                    .map_or(Thrusts::new(0.0, 0.0), |(_, t)| t);
                log.step(time_secs, &state, held, self.run.target(self.hold_point));
            }
            return None;
        }
        let thrusts = if self.armed {
            self.policy.act(&Observation {
                state,
                target: self.target(),
            })
        } else {
            Thrusts::new(0.0, 0.0)
        };
        self.last_actuator = Some((time_usec, thrusts));
        #[cfg(feature = "rerun")]
        if let Some(log) = self.flight_log.as_mut() {
            log.step(time_secs, &state, thrusts, self.run.target(self.hold_point));
        }
        Some(link::actuator_message(time_usec, thrusts))
    }

    // --- GCS messages ----------------------------------------------------------------------

    fn addressed_to_us(&self, message: &MavMessage) -> bool {
        let system_ok = message
            .target_system_id()
            .is_none_or(|s| s == 0 || s == self.system_id);
        let component_ok = message
            .target_component_id()
            .is_none_or(|c| c == 0 || c == COMPONENT_ID);
        system_ok && component_ok
    }

    fn on_gcs_frame(&mut self, link: usize, frame: Frame) {
        if !self.addressed_to_us(&frame.message) {
            return;
        }
        let peer = Peer {
            system_id: frame.header.system_id as u8,
            component_id: frame.header.component_id,
        };
        let now_ms = self.now_ms();
        match frame.message {
            MavMessage::HEARTBEAT(_) => {
                self.last_gcs_heartbeat = Some(Instant::now());
                if self.gcs_lost {
                    self.gcs_lost = false;
                    self.status(MavSeverity::MAV_SEVERITY_NOTICE, "GCS regained");
                }
            }
            MavMessage::COMMAND_LONG(c) => {
                let params = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                let result = self.on_command(link, c.command, params);
                self.ack_command(link, peer, c.command, result);
            }
            MavMessage::COMMAND_INT(c) => {
                let params = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                let result = self.on_command(link, c.command, params);
                self.ack_command(link, peer, c.command, result);
            }
            MavMessage::MISSION_COUNT(count) => {
                self.upload_link = link;
                let out = self.upload.on_count(peer, &count, now_ms);
                self.apply_upload(out);
            }
            MavMessage::MISSION_ITEM_INT(item) => self.on_item(link, peer, item, now_ms),
            #[allow(deprecated, reason = "pymavlink clients still send MISSION_ITEM")]
            MavMessage::MISSION_ITEM(item) => {
                self.on_item(link, peer, mission::item_to_int(&item), now_ms)
            }
            MavMessage::MISSION_REQUEST_LIST(r) => {
                let count = if r.mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION {
                    self.run.mission.len() as u16
                } else {
                    0
                };
                self.outbox.push((
                    Dest::Link(link),
                    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                        count,
                        target_system: peer.system_id,
                        target_component: peer.component_id,
                        mission_type: r.mission_type,
                        opaque_id: 0,
                    }),
                ));
            }
            MavMessage::MISSION_REQUEST_INT(r) => self.on_download_request(link, peer, r.seq, true),
            #[allow(deprecated, reason = "pymavlink clients still send MISSION_REQUEST")]
            MavMessage::MISSION_REQUEST(r) => self.on_download_request(link, peer, r.seq, false),
            MavMessage::MISSION_CLEAR_ALL(_) => {
                self.run.replace(mission::Mission::default());
                self.mission_ack(link, peer, MavMissionResult::MAV_MISSION_ACCEPTED);
                self.status(MavSeverity::MAV_SEVERITY_INFO, "Mission cleared");
                self.outbox.push((Dest::All, self.mission_current()));
            }
            MavMessage::MISSION_SET_CURRENT(s) => {
                self.set_current(s.seq);
            }
            _ => {}
        }
    }

    fn set_current(&mut self, seq: u16) -> bool {
        let ok = self.run.set_current(usize::from(seq));
        self.log_waypoints();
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
        self.outbox.push((Dest::All, self.mission_current()));
        ok
    }

    fn on_item(&mut self, link: usize, peer: Peer, item: MISSION_ITEM_INT_DATA, now_ms: u64) {
        let upload_link = if self.upload.in_progress() {
            self.upload_link
        } else {
            link
        };
        if upload_link != link {
            return;
        }
        self.upload_link = link;
        let out = self.upload.on_item(
            peer,
            &item,
            &self.run.mission,
            &self.config.home,
            &self.config.geofence,
            now_ms,
        );
        self.apply_upload(out);
    }

    fn apply_upload(&mut self, out: Vec<UploadOutput>) {
        for output in out {
            match output {
                UploadOutput::Send(message) => {
                    self.outbox.push((Dest::Link(self.upload_link), message))
                }
                UploadOutput::Status(severity, text) => self.status(severity, &text),
                UploadOutput::Committed(new_mission) => {
                    self.run.replace(new_mission);
                    self.log_waypoints();
                    if self.run.state == RunState::NoMission && self.mode == FlightMode::Mission {
                        self.mode = FlightMode::Hold;
                    }
                    self.outbox.push((Dest::All, self.mission_current()));
                }
            }
        }
    }

    fn on_download_request(&mut self, link: usize, peer: Peer, seq: u16, int: bool) {
        let Some(stored) = self.run.mission.items.get(usize::from(seq)) else {
            self.mission_ack(link, peer, MavMissionResult::MAV_MISSION_INVALID_SEQUENCE);
            return;
        };
        let mut item = stored.item.clone();
        item.target_system = peer.system_id;
        item.target_component = peer.component_id;
        item.current = u8::from(usize::from(seq) == self.run.current);
        #[allow(deprecated, reason = "answering MISSION_REQUEST needs MISSION_ITEM")]
        let message = if int {
            MavMessage::MISSION_ITEM_INT(item)
        } else {
            MavMessage::MISSION_ITEM(mission::item_to_float(&item))
        };
        self.outbox.push((Dest::Link(link), message));
    }

    fn mission_ack(&mut self, link: usize, peer: Peer, result: MavMissionResult) {
        self.outbox
            .push((Dest::Link(link), mission::ack(peer, result)));
    }

    fn ack_command(&mut self, link: usize, peer: Peer, command: MavCmd, result: MavResult) {
        self.outbox.push((
            Dest::Link(link),
            MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command,
                result,
                progress: 0,
                result_param2: 0,
                target_system: peer.system_id,
                target_component: peer.component_id,
            }),
        ));
    }

    fn start_mission(&mut self, first: Option<usize>) -> MavResult {
        if !self.run.start(first) {
            self.status(
                MavSeverity::MAV_SEVERITY_ERROR,
                "Mission start refused: no mission uploaded",
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        self.mode = FlightMode::Mission;
        self.log_waypoints();
        // Like every mission event: first a position stamped with its sim time.
        for message in self.telemetry() {
            self.outbox.push((Dest::All, message));
        }
        self.status(
            MavSeverity::MAV_SEVERITY_INFO,
            &format!(
                "Mission started at item {} of {}",
                self.run.current,
                self.run.mission.len()
            ),
        );
        self.outbox.push((Dest::All, self.mission_current()));
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn hold(&mut self, mode: FlightMode) -> MavResult {
        if self.run.state == RunState::Active {
            self.hold_point = Target::new(self.state.x_m, self.state.y_m);
            self.run.pause();
        }
        self.mode = mode;
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn on_command(&mut self, link: usize, command: MavCmd, p: [f32; 7]) -> MavResult {
        match command {
            MavCmd::MAV_CMD_MISSION_START => {
                let first = (p[0].is_finite() && p[0] >= 0.0)
                    .then_some(p[0] as usize)
                    .filter(|&f| f > 0);
                self.start_mission(first)
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let main = if p[1].is_finite() { p[1] as u8 } else { 0 };
                let sub = if p[2].is_finite() { p[2] as u8 } else { 0 };
                match (main, sub) {
                    (px4::MAIN_AUTO, px4::SUB_AUTO_MISSION) => self.start_mission(None),
                    (px4::MAIN_AUTO, px4::SUB_AUTO_LOITER) => self.hold(FlightMode::Hold),
                    (px4::MAIN_POSCTL, _) => self.hold(FlightMode::Position),
                    _ => {
                        self.status(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Mode {main}.{sub} not supported (AUTO.MISSION, AUTO.LOITER, POSCTL are)"),
                        );
                        MavResult::MAV_RESULT_UNSUPPORTED
                    }
                }
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if p[0] >= 0.5 {
                    if !self.armed {
                        self.armed = true;
                        self.status(MavSeverity::MAV_SEVERITY_INFO, "Armed");
                    }
                    MavResult::MAV_RESULT_ACCEPTED
                } else if p[1] == FORCE_DISARM {
                    self.armed = false;
                    self.status(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Disarmed in the air (forced): motors off",
                    );
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    self.status(
                        MavSeverity::MAV_SEVERITY_ERROR,
                        "Disarm refused: in the air (force with 21196)",
                    );
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = if p[0].is_finite() {
                    p[0] as u32
                } else {
                    u32::MAX
                };
                match self.message_by_id(id) {
                    Some(message) => {
                        self.outbox.push((Dest::Link(link), message));
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    None => MavResult::MAV_RESULT_UNSUPPORTED,
                }
            }
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
                let ok = p[0].is_finite() && p[0] >= 0.0 && self.set_current(p[0] as u16);
                if ok {
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.outbox
                    .push((Dest::Link(link), self.autopilot_version()));
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                self.outbox.push((Dest::Link(link), self.home_position()));
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = if p[0].is_finite() {
                    p[0] as u32
                } else {
                    u32::MAX
                };
                let Some(stream) = self.streams.iter_mut().find(|s| s.id == id) else {
                    return MavResult::MAV_RESULT_UNSUPPORTED;
                };
                // param2: interval in µs; -1 stops the stream, 0 restores the default.
                let micros = p[1];
                stream.interval = if !micros.is_finite() {
                    return MavResult::MAV_RESULT_DENIED;
                } else if micros < 0.0 {
                    None
                } else if micros == 0.0 {
                    Some(stream.default)
                } else {
                    Some(Duration::from_micros(micros as u64).max(MIN_STREAM_INTERVAL))
                };
                stream.next = Instant::now();
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }
}

/// The autopilot's component id: MAVSDK only discovers an autopilot speaking from 1.
const COMPONENT_ID: u8 = 1;

/// What the autopilot runs with besides its config, policy and links.
#[derive(Debug)]
pub struct Options {
    /// MAVLink system id. Default 1.
    pub system_id: u8,
    /// The file the policy came from: watched, and a replacement flown from the next step on.
    pub policy_path: Option<std::path::PathBuf>,
    /// Where to log the flight to rerun, if anywhere.
    #[cfg(feature = "rerun")]
    pub flight_log: Option<crate::rerun_log::FlightLog>,
    /// MAVLink 2 signing on the GCS links: everything sent is signed; everything received but
    /// HEARTBEAT must be signed with this key (telemetry stays readable without it).
    pub signing: Option<SigningKey>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            system_id: 1,
            policy_path: None,
            #[cfg(feature = "rerun")]
            flight_log: None,
            signing: None,
        }
    }
}

impl Autopilot {
    fn new(
        config: AutopilotConfig,
        options: Options,
        policy: Box<dyn Policy>,
        now: Instant,
    ) -> Self {
        let timings = config.link;
        Autopilot {
            config,
            system_id: options.system_id,
            policy,
            run: MissionRun::default(),
            upload: Upload::default(),
            upload_link: 0,
            mode: FlightMode::Hold,
            // As in the seed, the vehicle starts in the air at home, armed, holding position.
            armed: true,
            hold_point: Target::ORIGIN,
            state: State::START,
            sim_time_usec: None,
            last_actuator: None,
            last_sim_rx: now,
            last_sim_tx: now,
            sim_lost: false,
            started: now,
            sequence: 0,
            statustext_id: 0,
            outbox: Vec::new(),
            streams: TELEMETRY_IDS
                .iter()
                .map(|&id| (id, timings.telemetry_interval_ms))
                .chain(
                    STATUS_IDS
                        .iter()
                        .map(|&id| (id, timings.status_interval_ms)),
                )
                .map(|(id, ms)| Stream {
                    id,
                    default: Duration::from_millis(ms),
                    interval: Some(Duration::from_millis(ms)),
                    next: now,
                })
                .collect(),
            last_gcs_heartbeat: None,
            gcs_lost: false,
            signer: options.signing.clone().map(|key| Signer::new(key, 1)),
            verifier: options.signing.map(Verifier::new),
            last_signing_warning: None,
            // The first bad frame is logged at once; later ones at most every 10 s.
            logged_bad_frames: (0, now.checked_sub(Duration::from_secs(10)).unwrap_or(now)),
            #[cfg(feature = "rerun")]
            flight_log: options.flight_log,
            watch: options.policy_path.map(|path| PolicyWatch {
                seen: fingerprint(&path),
                path,
                pending: None,
                next_poll: now + POLICY_POLL,
            }),
            report: ServiceReport::default(),
        }
    }
}

/// Runs the autopilot until `shutdown` resolves.
pub async fn run(
    config: AutopilotConfig,
    options: Options,
    policy: Box<dyn Policy>,
    sim: SimLink,
    gcs: Vec<GcsLink>,
    shutdown: impl Future<Output = ()>,
) -> ServiceReport {
    let timings = config.link;
    let now = Instant::now();
    let mut autopilot = Autopilot::new(config, options, policy, now);
    let mut links: Vec<Gcs> = Vec::new();
    let (tx, mut rx) = mpsc::channel::<(usize, Vec<u8>, SocketAddr)>(1024);
    let mut readers = tokio::task::JoinSet::new();
    for (index, spec) in gcs.into_iter().enumerate() {
        let socket = Arc::new(spec.socket);
        links.push(Gcs {
            socket: socket.clone(),
            peer: spec.default_peer,
        });
        let tx = tx.clone();
        readers.spawn(async move {
            let mut buffer = vec![0u8; 2048];
            loop {
                match socket.recv_from(&mut buffer).await {
                    Ok((len, from)) => {
                        if tx
                            .send((index, buffer[..len].to_vec(), from))
                            .await
                            .is_err()
                        {
                            break;
                        }
                    }
                    Err(error) => tracing::debug!(link = index, %error, "receive failed"),
                }
            }
        });
    }
    drop(tx);

    let mut ticks = interval(Duration::from_millis(10));
    ticks.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut heartbeat = interval(Duration::from_secs(1));
    heartbeat.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let sim_retry = Duration::from_millis(timings.sim_retry_ms);
    let sim_lost_after = Duration::from_millis(timings.sim_lost_ms);
    let mut sim_buffer = vec![0u8; 2048];
    tokio::pin!(shutdown);
    tracing::info!(policy = autopilot.policy.name(), sim = %sim.address, links = links.len(), "autopilot running");
    #[cfg(feature = "rerun")]
    if let Some(log) = &autopilot.flight_log {
        log.policy(0.0, &format!("Policy {}", autopilot.policy.name()));
    }

    loop {
        tokio::select! {
            () = &mut shutdown => break,
            received = sim.socket.recv_from(&mut sim_buffer) => {
                let Ok((len, _from)) = received else { continue };
                // Everything already queued too: acting on the newest state only keeps a
                // backlog (after a stall, in real time) from turning into control latency.
                let mut states = Vec::new();
                let mut decode = |bytes: &[u8], autopilot: &mut Autopilot| {
                    for frame in link::decode_datagram(bytes, &mut autopilot.report.sim_decode) {
                        states.extend(link::parse_state(&frame.message));
                    }
                };
                decode(&sim_buffer[..len], &mut autopilot);
                while let Ok((len, _from)) = sim.socket.try_recv_from(&mut sim_buffer) {
                    decode(&sim_buffer[..len], &mut autopilot);
                }
                // A copy right behind its original (the sim re-sends on retries) is not newer.
                states.dedup_by_key(|(time_usec, _)| *time_usec);
                let mut reply = None;
                let last = states.len().saturating_sub(1);
                for (index, (time_usec, state)) in states.into_iter().enumerate() {
                    reply = autopilot.on_sim_state(time_usec, state, index == last).or(reply);
                }
                if let Some(message) = reply {
                    send_sim(&mut autopilot, &sim, &message).await;
                }
            }
            Some((index, bytes, from)) = rx.recv() => {
                let frames = link::decode_datagram(&bytes, &mut autopilot.report.gcs_decode);
                if !frames.is_empty() {
                    links[index].peer = Some(from);
                }
                for frame in frames {
                    if autopilot.signature_accepted(&frame) {
                        autopilot.on_gcs_frame(index, frame);
                    }
                }
            }
            _ = heartbeat.tick() => {
                let beat = autopilot.heartbeat();
                autopilot.outbox.push((Dest::All, beat.clone()));
                // The sim answers a heartbeat with its state: how a flight (re)starts.
                send_sim(&mut autopilot, &sim, &beat).await;
            }
            _ = ticks.tick() => {
                let now = Instant::now();
                autopilot.stream_due(now);
                autopilot.poll_policy(now);
                autopilot.check_gcs(now);
                autopilot.log_bad_frames(now);
                let out = autopilot.upload.on_tick(autopilot.now_ms());
                autopilot.apply_upload(out);
                if now.duration_since(autopilot.last_sim_rx) >= sim_lost_after && !autopilot.sim_lost {
                    autopilot.sim_lost = true;
                    autopilot.status(MavSeverity::MAV_SEVERITY_CRITICAL, "Sim link lost: no state for 2 s");
                }
                if now.duration_since(autopilot.last_sim_tx) >= sim_retry {
                    // Lockstep recovery: the state or our answer was lost; ask again.
                    if autopilot.last_actuator.is_some() {
                        autopilot.report.actuator_retries += 1;
                    }
                    let message = autopilot
                        .last_actuator
                        .map(|(t, thrusts)| link::actuator_message(t, thrusts))
                        .unwrap_or_else(|| autopilot.heartbeat());
                    send_sim(&mut autopilot, &sim, &message).await;
                }
            }
        }
        flush(&mut autopilot, &links).await;
    }
    readers.abort_all();
    autopilot.report.final_state = autopilot.state;
    autopilot.report.sim_time_usec = autopilot.sim_time_usec.unwrap_or(0);
    tracing::info!(report = ?autopilot.report, "autopilot stopped");
    autopilot.report
}

async fn send_sim(autopilot: &mut Autopilot, sim: &SimLink, message: &MavMessage) {
    let header = autopilot.header();
    let bytes = link::encode(MavlinkVersion::V2, header, message);
    autopilot.last_sim_tx = Instant::now();
    if let Err(error) = sim.socket.send_to(&bytes, sim.address).await {
        autopilot.report.send_errors += 1;
        tracing::debug!(%error, "sim send failed");
    }
}

async fn flush(autopilot: &mut Autopilot, links: &[Gcs]) {
    let outbox = std::mem::take(&mut autopilot.outbox);
    for (dest, message) in outbox {
        let header = autopilot.header();
        let bytes = match autopilot.signer.as_mut() {
            Some(signer) => {
                let unix_secs = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0.0, |d| d.as_secs_f64());
                signer.encode(header, &message, timestamp_from_unix_secs(unix_secs))
            }
            None => link::encode(MavlinkVersion::V2, header, &message),
        };
        let targets: Vec<usize> = match dest {
            Dest::All => (0..links.len()).collect(),
            Dest::Link(i) => vec![i],
        };
        for i in targets {
            let Some(link) = links.get(i) else { continue };
            let Some(peer) = link.peer else { continue };
            if let Err(error) = link.socket.send_to(&bytes, peer).await {
                autopilot.report.send_errors += 1;
                tracing::debug!(link = i, %peer, %error, "send failed");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use mavlink::dialects::common::{
        COMMAND_LONG_DATA, MISSION_CLEAR_ALL_DATA, MISSION_REQUEST_INT_DATA,
        MISSION_REQUEST_LIST_DATA, MISSION_SET_CURRENT_DATA, MavFrame,
    };
    use proptest::prelude::*;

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
                let _ = autopilot.on_sim_state(step * 10_000, state, true);
                return;
            }
        };
        autopilot.on_gcs_frame(0, frame(message));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// Any sequence of commands, mission traffic and sim states: no panic, every message
        /// we would send encodes, and the stored mission is always whole and valid.
        #[test]
        fn random_gcs_and_sim_traffic_keeps_the_autopilot_consistent(
            events in proptest::collection::vec(event(), 0..80),
        ) {
            let policy = Box::new(crate::Heuristic::default());
            let mut autopilot = Autopilot::new(AutopilotConfig::default(), Options::default(), policy, Instant::now());
            let fence = autopilot.config.geofence;
            for (step, event) in events.into_iter().enumerate() {
                apply(&mut autopilot, event, step as u64 + 1);
                for (_, message) in std::mem::take(&mut autopilot.outbox) {
                    let bytes = link::encode(MavlinkVersion::V2, autopilot.header(), &message);
                    prop_assert!(!bytes.is_empty());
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
