//! Telemetry: the messages that describe the vehicle, and the streams that send them on wall
//! time at intervals a GCS may change (SET_MESSAGE_INTERVAL). Sans-IO: builders take a
//! [`Snapshot`], streams take `now`.
//!
//! Sim time is the vehicle's boot time (`time_boot_ms`): stamps match the flight, not the wall.

use std::time::{Duration, Instant};

use mavlink::MessageData;
use mavlink::dialects::common::{
    ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA,
    HEARTBEAT_DATA, HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA, MISSION_CURRENT_DATA,
    MavAutopilot, MavLandedState, MavModeFlag, MavProtocolCapability, MavResult, MavState,
    MavSysStatusSensor, MavType, MavVtolState, MissionState, SYS_STATUS_DATA,
};
use sitl_link::MavMessage;
use sitl_link::frames::{Home, SimVector, aerospace_pitch_from_sim, int, ned_from_sim};
use vehicle_sim::{State, World};

use super::commander::FlightMode;
use crate::mission::{MissionRun, RunState};

/// Message ids by name (the dialect's own constants).
pub mod ids {
    use super::*;

    pub const HEARTBEAT: u32 = HEARTBEAT_DATA::ID;
    pub const SYS_STATUS: u32 = SYS_STATUS_DATA::ID;
    pub const ATTITUDE: u32 = ATTITUDE_DATA::ID;
    pub const LOCAL_POSITION_NED: u32 = LOCAL_POSITION_NED_DATA::ID;
    pub const GLOBAL_POSITION_INT: u32 = GLOBAL_POSITION_INT_DATA::ID;
    pub const MISSION_CURRENT: u32 = MISSION_CURRENT_DATA::ID;
    pub const AUTOPILOT_VERSION: u32 = AUTOPILOT_VERSION_DATA::ID;
    pub const HOME_POSITION: u32 = HOME_POSITION_DATA::ID;
    pub const EXTENDED_SYS_STATE: u32 = EXTENDED_SYS_STATE_DATA::ID;
}

/// The fast streams ([`crate::service::LinkTimings::telemetry_interval_ms`]).
pub const POSITION_STREAMS: [u32; 3] = [
    ids::ATTITUDE,
    ids::LOCAL_POSITION_NED,
    ids::GLOBAL_POSITION_INT,
];
/// The status streams ([`crate::service::LinkTimings::status_interval_ms`]).
pub const STATUS_STREAMS: [u32; 4] = [
    ids::SYS_STATUS,
    ids::EXTENDED_SYS_STATE,
    ids::MISSION_CURRENT,
    ids::HOME_POSITION,
];
/// Fastest stream SET_MESSAGE_INTERVAL may ask for.
pub const MIN_STREAM_INTERVAL: Duration = Duration::from_millis(1);

/// What the simulated vehicle has: IMU, magnetometer, barometer and GPS (the sim's state is
/// exact), attitude and position control, motor outputs, the geofence, and a passed pre-arm
/// check (it flies armed from the start).
const SIMULATED_SENSORS: MavSysStatusSensor = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_AHRS)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE)
    .union(MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK);

/// The PX4 release whose conventions (custom modes, mission and command handling) this
/// autopilot follows, as AUTOPILOT_VERSION reports it: QGroundControl needs >= 1.4.1.
pub const PX4_VERSION: (u8, u8, u8) = (1, 15, 0);

/// What the messages describe, at one moment.
#[derive(Debug, Clone, Copy)]
pub struct Snapshot<'a> {
    pub state: &'a State,
    /// Sim time of `state`, µs (0 before the first state).
    pub sim_time_usec: u64,
    pub mode: FlightMode,
    pub armed: bool,
    pub run: &'a MissionRun,
    pub home: &'a Home,
    /// The geofence (the world): SYS_STATUS reports it healthy while the vehicle is inside.
    pub geofence: &'a World,
    /// Frames refused on any link so far.
    pub errors_comm: u64,
}

impl Snapshot<'_> {
    fn time_boot_ms(&self) -> u32 {
        (self.sim_time_usec / 1000) as u32
    }

    pub fn heartbeat(&self) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        if matches!(
            self.mode,
            FlightMode::Mission | FlightMode::Hold | FlightMode::Return
        ) {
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

    /// ATTITUDE, LOCAL_POSITION_NED and GLOBAL_POSITION_INT: where the vehicle is.
    pub fn position(&self) -> [MavMessage; 3] {
        let s = self.state;
        let time_boot_ms = self.time_boot_ms();
        let position_ned = ned_from_sim(SimVector::new(s.x_m, s.y_m));
        let velocity_ned = ned_from_sim(SimVector::new(s.velocity_x_mps, s.velocity_y_mps));
        let global = self.home.global_from_ned(position_ned);
        [
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms,
                roll: 0.0,
                pitch: aerospace_pitch_from_sim(s.pitch_rad) as f32,
                yaw: 0.0,
                rollspeed: 0.0,
                pitchspeed: aerospace_pitch_from_sim(s.pitch_velocity_radps) as f32,
                yawspeed: 0.0,
            }),
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms,
                x: position_ned.x as f32,
                y: position_ned.y as f32,
                z: position_ned.z as f32,
                vx: velocity_ned.x as f32,
                vy: velocity_ned.y as f32,
                vz: velocity_ned.z as f32,
            }),
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms,
                lat: int::degrees_e7(global.latitude_deg),
                lon: int::degrees_e7(global.longitude_deg),
                alt: int::millimetres(global.altitude_amsl_m),
                relative_alt: int::millimetres(-position_ned.z),
                vx: int::centimetres_per_sec(velocity_ned.x),
                vy: int::centimetres_per_sec(velocity_ned.y),
                vz: int::centimetres_per_sec(velocity_ned.z),
                hdg: 0,
            }),
        ]
    }

    pub fn mission_current(&self) -> MavMessage {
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

    pub fn home_position(&self) -> MavMessage {
        let home = self.home.global();
        MavMessage::HOME_POSITION(HOME_POSITION_DATA {
            latitude: int::degrees_e7(home.latitude_deg),
            longitude: int::degrees_e7(home.longitude_deg),
            altitude: int::millimetres(home.altitude_amsl_m),
            q: [1.0, 0.0, 0.0, 0.0],
            time_usec: self.sim_time_usec,
            ..Default::default()
        })
    }

    /// SYS_STATUS as PX4 SITL reports a simulated vehicle: its sensors (perfect, so present,
    /// enabled and healthy: what MAVSDK's health and QGroundControl's readiness read), the
    /// controllers, the geofence (healthy while inside the world) and the pre-arm check.
    pub fn sys_status(&self) -> MavMessage {
        let present = SIMULATED_SENSORS;
        let mut health = present;
        if !self.geofence.contains(self.state.x_m, self.state.y_m) {
            health.remove(MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE);
        }
        MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            onboard_control_sensors_present: present,
            onboard_control_sensors_enabled: present,
            onboard_control_sensors_health: health,
            voltage_battery: u16::MAX,
            current_battery: -1,
            battery_remaining: -1,
            // Frames refused on any link (bad CRC, truncated, unknown, garbage).
            errors_comm: self.errors_comm.min(u64::from(u16::MAX)) as u16,
            ..Default::default()
        })
    }

    pub fn extended_sys_state(&self) -> MavMessage {
        MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR,
        })
    }

    /// The current value of a message we can send on request or stream, by id.
    pub fn message(&self, id: u32) -> Option<MavMessage> {
        let [attitude, local, global] = self.position();
        match id {
            ids::HEARTBEAT => Some(self.heartbeat()),
            ids::AUTOPILOT_VERSION => Some(autopilot_version()),
            ids::HOME_POSITION => Some(self.home_position()),
            ids::SYS_STATUS => Some(self.sys_status()),
            ids::EXTENDED_SYS_STATE => Some(self.extended_sys_state()),
            ids::MISSION_CURRENT => Some(self.mission_current()),
            ids::ATTITUDE => Some(attitude),
            ids::LOCAL_POSITION_NED => Some(local),
            ids::GLOBAL_POSITION_INT => Some(global),
            _ => None,
        }
    }
}

/// `version` as the 8 printable bytes of AUTOPILOT_VERSION's custom version fields (padded
/// with spaces: MAVSDK prints them as text).
fn custom_version(version: &str) -> [u8; 8] {
    let mut bytes = [b' '; 8];
    for (slot, byte) in bytes
        .iter_mut()
        .zip(version.bytes().filter(u8::is_ascii_graphic))
    {
        *slot = byte;
    }
    bytes
}

/// AUTOPILOT_VERSION: the PX4 release we follow, our own version, and the capabilities we
/// have (MISSION_INT is the one MAVSDK insists on before it uploads anything).
pub fn autopilot_version() -> MavMessage {
    let (major, minor, patch) = PX4_VERSION;
    // FIRMWARE_VERSION_TYPE_OFFICIAL (255) in the low byte: a release.
    let px4 = (u32::from(major) << 24) | (u32::from(minor) << 16) | (u32::from(patch) << 8) | 0xFF;
    let ours = custom_version(env!("CARGO_PKG_VERSION"));
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
        uid: 1,
        flight_sw_version: px4,
        middleware_sw_version: px4,
        flight_custom_version: ours,
        middleware_custom_version: ours,
        os_custom_version: custom_version("sitl"),
        ..Default::default()
    })
}

/// A message streamed at an interval of wall time.
#[derive(Debug)]
struct Stream {
    id: u32,
    default: Duration,
    interval: Option<Duration>,
    next: Instant,
}

/// The streamed messages and when each is due.
#[derive(Debug)]
pub struct Streams {
    streams: Vec<Stream>,
}

impl Streams {
    /// Every stream due at once, then at its default interval.
    pub fn new(position_interval: Duration, status_interval: Duration, now: Instant) -> Self {
        let streams = POSITION_STREAMS
            .iter()
            .map(|&id| (id, position_interval))
            .chain(STATUS_STREAMS.iter().map(|&id| (id, status_interval)))
            .map(|(id, default)| Stream {
                id,
                default,
                interval: Some(default),
                next: now,
            })
            .collect();
        Self { streams }
    }

    /// The ids due at `now`, in stream order; each is scheduled one interval on.
    pub fn due(&mut self, now: Instant) -> Vec<u32> {
        self.streams
            .iter_mut()
            .filter_map(|stream| {
                let interval = stream.interval?;
                (now >= stream.next).then(|| {
                    stream.next = now + interval;
                    stream.id
                })
            })
            .collect()
    }

    /// SET_MESSAGE_INTERVAL: param1 the id, param2 the interval in µs; -1 stops the stream,
    /// 0 restores its default. The stream is due at once.
    pub fn set_interval(&mut self, id: f32, interval_usec: f32, now: Instant) -> MavResult {
        let id = if id.is_finite() { id as u32 } else { u32::MAX };
        let Some(stream) = self.streams.iter_mut().find(|s| s.id == id) else {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        };
        stream.interval = if !interval_usec.is_finite() {
            return MavResult::MAV_RESULT_DENIED;
        } else if interval_usec < 0.0 {
            None
        } else if interval_usec == 0.0 {
            Some(stream.default)
        } else {
            Some(Duration::from_micros(interval_usec as u64).max(MIN_STREAM_INTERVAL))
        };
        stream.next = now;
        MavResult::MAV_RESULT_ACCEPTED
    }
}

#[cfg(test)]
mod tests;
