//! The sim link's message pair (vehicle-sim <-> autopilot), as plain numbers so this crate
//! knows nothing of the flight model:
//! - autopilot -> sim: `HIL_ACTUATOR_CONTROLS`, `controls[0]` / `controls[1]` = left / right
//!   thrust in [0, 1], `time_usec` = the sim time of the state the command answers.
//! - sim -> autopilot: `DEBUG_FLOAT_ARRAY` named `SIM_STATE`, `time_usec` = sim time,
//!   `data[0..6]` = x, y, velocity_x, velocity_y, pitch, pitch_velocity as `f32` (what any
//!   MAVLink reader sees), `data[6..12]` = the `f64` remainders (`value - f32(value)`), so the
//!   autopilot recovers the state to ~1e-15, and `data[12]` = the sim's step index modulo 2^24.

use mavlink::dialects::common::{DEBUG_FLOAT_ARRAY_DATA, HIL_ACTUATOR_CONTROLS_DATA, MavMessage};

/// The `DEBUG_FLOAT_ARRAY` name of the sim's state message.
pub const SIM_STATE_NAME: &str = "SIM_STATE";

fn split(value: f64) -> (f32, f32) {
    let high = value as f32;
    (high, (value - f64::from(high)) as f32)
}

/// The sim's state message for `time_usec`.
pub fn state_message(time_usec: u64, step_index: u64, state: &[f64; 6]) -> MavMessage {
    let mut data = [0.0f32; 58];
    for (i, &value) in state.iter().enumerate() {
        let (high, low) = split(value);
        data[i] = high;
        data[6 + i] = low;
    }
    data[12] = (step_index % (1 << 24)) as f32;
    MavMessage::DEBUG_FLOAT_ARRAY(DEBUG_FLOAT_ARRAY_DATA {
        time_usec,
        array_id: 0,
        name: SIM_STATE_NAME.into(),
        data,
    })
}

/// The state and time of a sim state message, if `message` is one.
pub fn parse_state(message: &MavMessage) -> Option<(u64, [f64; 6])> {
    let MavMessage::DEBUG_FLOAT_ARRAY(d) = message else {
        return None;
    };
    if d.name.to_str().ok()? != SIM_STATE_NAME {
        return None;
    }
    let v = |i: usize| f64::from(d.data[i]) + f64::from(d.data[6 + i]);
    Some((d.time_usec, std::array::from_fn(v)))
}

/// The autopilot's actuator message answering the state at `time_usec`.
pub fn actuator_message(time_usec: u64, [left, right]: [f64; 2]) -> MavMessage {
    let mut controls = [0.0f32; 16];
    controls[0] = left as f32;
    controls[1] = right as f32;
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        controls,
        ..Default::default()
    })
}

/// The time and raw (unclamped) thrusts of an actuator message, if `message` is one.
pub fn parse_actuators(message: &MavMessage) -> Option<(u64, [f64; 2])> {
    let MavMessage::HIL_ACTUATOR_CONTROLS(d) = message else {
        return None;
    };
    Some((
        d.time_usec,
        [f64::from(d.controls[0]), f64::from(d.controls[1])],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DecodeStats, Sender, decode_datagram};

    /// `message` encoded as a frame and decoded again.
    fn over_the_wire(message: &MavMessage) -> MavMessage {
        let bytes = Sender::new(1, 1, None).encode(message, 0.0);
        let mut frames = decode_datagram(&bytes, &mut DecodeStats::default());
        frames.remove(0).message
    }

    #[test]
    fn state_message_carries_f64_precision() {
        let state = [
            0.123_456_789_012_345_6,
            -0.3,
            1e-9,
            -0.777_777_777_777,
            0.1,
            -2.5,
        ];
        let message = over_the_wire(&state_message(1_230_000, 123, &state));
        let (time, decoded) = parse_state(&message).unwrap();
        assert_eq!(time, 1_230_000);
        for (a, b) in decoded.iter().zip(state) {
            assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn actuators_round_trip() {
        let message = over_the_wire(&actuator_message(10_000, [0.25, 0.75]));
        assert_eq!(parse_actuators(&message), Some((10_000, [0.25, 0.75])));
    }

    #[test]
    fn other_messages_are_neither() {
        let heartbeat = MavMessage::HEARTBEAT(Default::default());
        assert_eq!(parse_state(&heartbeat), None);
        assert_eq!(parse_actuators(&heartbeat), None);
    }
}
