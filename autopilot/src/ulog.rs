//! A flight as a ULog, PX4's log format (docs.px4.io, "ULog File Format"), so pyulog,
//! PlotJuggler and Flight Review open it: a header, the formats and info of the definitions
//! section, then one subscription (`A`) per topic and its samples (`D`), and the events as
//! logged strings (`L`).
//!
//! Topics carry PX4's names and field names where PX4 has them, in PX4's frames (local NED from
//! home, attitude as a Hamilton quaternion w, x, y, z): `vehicle_local_position`,
//! `vehicle_attitude`, `actuator_motors` (PX4's 12 controls, NaN where there is no motor),
//! `position_setpoint` (the target chased) and `mission_result`; the policy's decisions are
//! `policy_decision`, a topic of our own. Timestamps are sim time, us, as PX4's are time since
//! boot. Fields are written packed (ULog has no alignment), little-endian.

use std::io::{self, Write};

use sitl_link::frames::{SimVector, aerospace_pitch_from_sim, ned_from_sim};
use vehicle_sim::{State, Target, Thrusts};

const MAGIC: &[u8; 7] = b"ULog\x01\x12\x35";
const VERSION: u8 = 1;

/// The topics, in subscription order: (message id, name, format).
const TOPICS: [(u16, &str, &str); 6] = [
    (
        0,
        "vehicle_local_position",
        "uint64_t timestamp;bool xy_valid;bool z_valid;bool v_xy_valid;bool v_z_valid;\
         float x;float y;float z;float vx;float vy;float vz;float heading;",
    ),
    (1, "vehicle_attitude", "uint64_t timestamp;float[4] q;"),
    (
        2,
        "actuator_motors",
        "uint64_t timestamp;uint16_t reversible_flags;float[12] control;",
    ),
    (
        3,
        "position_setpoint",
        "uint64_t timestamp;bool valid;uint8_t type;float x;float y;float z;",
    ),
    (
        4,
        "mission_result",
        "uint64_t timestamp;int32_t seq_reached;uint16_t seq_current;uint16_t seq_total;\
         bool valid;bool finished;",
    ),
    (
        5,
        "policy_decision",
        "uint64_t timestamp;float thrust_left;float thrust_right;float target_north;\
         float target_up;",
    ),
];
const LOCAL_POSITION: u16 = 0;
const ATTITUDE: u16 = 1;
const MOTORS: u16 = 2;
const SETPOINT: u16 = 3;
const MISSION: u16 = 4;
const DECISION: u16 = 5;
/// PX4's `position_setpoint` type of a plain waypoint (SETPOINT_TYPE_POSITION).
const SETPOINT_TYPE_POSITION: u8 = 0;

/// ULog's logged-string levels (the Linux kernel's, as ASCII digits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Error = b'3' as isize,
    Warning = b'4' as isize,
    Info = b'6' as isize,
}

/// Where the mission stands, as PX4's `mission_result` says it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MissionResult {
    /// The last item reached, -1 before the first.
    pub seq_reached: i32,
    pub seq_current: u16,
    pub seq_total: u16,
    pub finished: bool,
}

/// Writes a ULog to `W` as the flight goes.
#[derive(Debug)]
pub struct UlogWriter<W: Write> {
    out: W,
    /// A sample's payload, reused: a flight writes six samples a step.
    payload: Vec<u8>,
}

/// One message: its 3-byte header and `payload`.
fn message(out: &mut impl Write, kind: u8, payload: &[u8]) -> io::Result<()> {
    let size = u16::try_from(payload.len())
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "ULog message over 64 KiB"))?;
    out.write_all(&size.to_le_bytes())?;
    out.write_all(&[kind])?;
    out.write_all(payload)
}

/// An `I` message: `key` is "type name" (e.g. `char[15] sys_name`).
fn info(out: &mut impl Write, key: &str, value: &[u8]) -> io::Result<()> {
    let mut payload = vec![u8::try_from(key.len()).unwrap_or(u8::MAX)];
    payload.extend_from_slice(key.as_bytes());
    payload.extend_from_slice(value);
    message(out, b'I', &payload)
}

fn usec(time_secs: f64) -> u64 {
    (time_secs * 1e6).round() as u64
}

impl<W: Write> UlogWriter<W> {
    /// The header, the definitions and a subscription to every topic; `system` names the
    /// software (the `sys_name` info).
    pub fn new(mut out: W, system: &str) -> io::Result<Self> {
        out.write_all(MAGIC)?;
        out.write_all(&[VERSION])?;
        out.write_all(&0u64.to_le_bytes())?;
        // Flag bits: no compatible or incompatible flags, no appended data.
        message(&mut out, b'B', &[0u8; 40])?;
        info(
            &mut out,
            &format!("char[{}] sys_name", system.len()),
            system.as_bytes(),
        )?;
        for (_, name, format) in TOPICS {
            message(&mut out, b'F', format!("{name}:{format}").as_bytes())?;
        }
        for (id, name, _) in TOPICS {
            let mut payload = vec![0u8]; // multi_id: one instance of each
            payload.extend_from_slice(&id.to_le_bytes());
            payload.extend_from_slice(name.as_bytes());
            message(&mut out, b'A', &payload)?;
        }
        Ok(Self {
            out,
            payload: Vec::with_capacity(64),
        })
    }

    /// A `D` message of topic `id`: its timestamp, then what `fields` appends.
    fn data(
        &mut self,
        id: u16,
        timestamp_us: u64,
        fields: impl FnOnce(&mut Vec<u8>),
    ) -> io::Result<()> {
        self.payload.clear();
        self.payload.extend_from_slice(&id.to_le_bytes());
        self.payload.extend_from_slice(&timestamp_us.to_le_bytes());
        fields(&mut self.payload);
        message(&mut self.out, b'D', &self.payload)
    }

    /// The state after a step, the thrusts that made it and the target chased.
    pub fn step(
        &mut self,
        time_secs: f64,
        state: &State,
        thrusts: Thrusts,
        target: Target,
    ) -> io::Result<()> {
        let t = usec(time_secs);
        let floats = |out: &mut Vec<u8>, values: &[f64]| {
            for &value in values {
                out.extend_from_slice(&(value as f32).to_le_bytes());
            }
        };
        let position = ned_from_sim(SimVector::new(state.x_m, state.y_m));
        let velocity = ned_from_sim(SimVector::new(state.velocity_x_mps, state.velocity_y_mps));
        self.data(LOCAL_POSITION, t, |out| {
            out.extend_from_slice(&[1, 1, 1, 1]);
            let (p, v) = (position, velocity);
            // Heading last: facing North, always.
            floats(out, &[p.x, p.y, p.z, v.x, v.y, v.z, 0.0]);
        })?;

        // Nose-up aerospace pitch about the body y axis (East on the plane), roll and yaw 0.
        let half = aerospace_pitch_from_sim(state.pitch_rad) / 2.0;
        self.data(ATTITUDE, t, |out| {
            floats(out, &[half.cos(), 0.0, half.sin(), 0.0]);
        })?;

        self.data(MOTORS, t, |out| {
            out.extend_from_slice(&0u16.to_le_bytes());
            floats(out, &[thrusts.left, thrusts.right]);
            for _ in 2..12 {
                out.extend_from_slice(&f32::NAN.to_le_bytes());
            }
        })?;

        let setpoint = ned_from_sim(SimVector::new(target.x_m, target.y_m));
        self.data(SETPOINT, t, |out| {
            out.extend_from_slice(&[1, SETPOINT_TYPE_POSITION]);
            floats(out, &[setpoint.x, setpoint.y, setpoint.z]);
        })?;

        self.data(DECISION, t, |out| {
            floats(out, &[thrusts.left, thrusts.right, target.x_m, target.y_m]);
        })
    }

    /// Where the mission stands.
    pub fn mission(&mut self, time_secs: f64, result: MissionResult) -> io::Result<()> {
        self.data(MISSION, usec(time_secs), |out| {
            out.extend_from_slice(&result.seq_reached.to_le_bytes());
            out.extend_from_slice(&result.seq_current.to_le_bytes());
            out.extend_from_slice(&result.seq_total.to_le_bytes());
            out.extend_from_slice(&[1, u8::from(result.finished)]);
        })
    }

    /// An event, as a logged string.
    pub fn log(&mut self, time_secs: f64, level: LogLevel, text: &str) -> io::Result<()> {
        let mut payload = vec![level as u8];
        payload.extend_from_slice(&usec(time_secs).to_le_bytes());
        payload.extend_from_slice(text.as_bytes());
        message(&mut self.out, b'L', &payload)
    }

    /// Flushes what is buffered.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The messages after the 16-byte header: (kind, payload).
    fn messages(bytes: &[u8]) -> Vec<(u8, Vec<u8>)> {
        let mut at = 16;
        let mut out = Vec::new();
        while at < bytes.len() {
            let size = usize::from(u16::from_le_bytes([bytes[at], bytes[at + 1]]));
            out.push((bytes[at + 2], bytes[at + 3..at + 3 + size].to_vec()));
            at += 3 + size;
        }
        assert_eq!(at, bytes.len(), "messages end where the file does");
        out
    }

    /// The packed size of a format's fields, bytes.
    fn size_of(format: &str) -> usize {
        format
            .split(';')
            .filter(|f| !f.is_empty())
            .map(|field| {
                let kind = field.split(' ').next().unwrap();
                let (base, count) = match kind.split_once('[') {
                    Some((base, n)) => (base, n.trim_end_matches(']').parse().unwrap()),
                    None => (kind, 1),
                };
                let bytes = match base {
                    "uint64_t" => 8,
                    "float" | "int32_t" => 4,
                    "uint16_t" => 2,
                    "bool" | "uint8_t" => 1,
                    other => panic!("{other}"),
                };
                bytes * count
            })
            .sum()
    }

    #[test]
    fn every_sample_is_as_long_as_its_format_says() {
        let mut log = UlogWriter::new(Vec::new(), "learning-to-fly").unwrap();
        let state = State::from_array([0.1, 0.2, 0.3, -0.4, 0.25, 0.0]);
        log.step(0.01, &state, Thrusts::new(0.5, 0.6), Target::new(0.3, -0.2))
            .unwrap();
        let result = MissionResult {
            seq_reached: -1,
            seq_current: 0,
            seq_total: 3,
            finished: false,
        };
        log.mission(0.01, result).unwrap();
        log.log(0.02, LogLevel::Info, "reached seq=0").unwrap();
        let bytes = log.out;
        assert_eq!(&bytes[..7], MAGIC);
        let all = messages(&bytes);
        assert_eq!(all[0], (b'B', vec![0; 40]), "the flag bits come first");
        let samples: Vec<_> = all.iter().filter(|(kind, _)| *kind == b'D').collect();
        assert_eq!(samples.len(), TOPICS.len());
        for (_, payload) in samples {
            let id = u16::from_le_bytes([payload[0], payload[1]]);
            let (_, name, format) = TOPICS[usize::from(id)];
            assert_eq!(payload.len() - 2, size_of(format), "{name}");
        }
        let (kind, logged) = all.last().unwrap();
        assert_eq!((*kind, logged[0]), (b'L', b'6'));
        assert_eq!(&logged[9..], b"reached seq=0");
    }

    #[test]
    fn position_and_attitude_are_in_px4_frames() {
        let mut log = UlogWriter::new(Vec::new(), "x").unwrap();
        // North 0.1, up 0.2, sim pitch 0.3 (nose down): NED z -0.2, quaternion y < 0.
        let state = State::from_array([0.1, 0.2, 0.0, 0.0, 0.3, 0.0]);
        log.step(1.0, &state, Thrusts::new(0.5, 0.5), Target::new(0.0, 0.0))
            .unwrap();
        let all = messages(&log.out);
        let sample = |id: u16| {
            all.iter()
                .find(|(k, p)| *k == b'D' && p[..2] == id.to_le_bytes())
                .map(|(_, p)| p[10..].to_vec())
                .unwrap()
        };
        let float =
            |bytes: &[u8], at: usize| f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
        let position = sample(LOCAL_POSITION);
        assert_eq!((float(&position, 4), float(&position, 12)), (0.1, -0.2));
        let attitude = sample(ATTITUDE);
        assert!((float(&attitude, 8) - (-0.15f64).sin() as f32).abs() < 1e-7);
        let timestamp = &all.iter().find(|(k, _)| *k == b'D').unwrap().1[2..10];
        assert_eq!(u64::from_le_bytes(timestamp.try_into().unwrap()), 1_000_000);
    }
}
