//! The sim link's message pair (vehicle-sim <-> autopilot), as plain numbers so this crate
//! knows nothing of the flight model:
//! - autopilot -> sim: `HIL_ACTUATOR_CONTROLS`, `controls[0]` / `controls[1]` = left / right
//!   thrust in [0, 1] as `f32`, `controls[2..4]` and `controls[4..6]` the rest of each `f64`
//!   (below), `time_usec` = the sim time of the state the command answers.
//! - sim -> autopilot: `DEBUG_FLOAT_ARRAY` named `SIM_STATE`, `time_usec` = sim time,
//!   `data[0..6]` = x, y, velocity_x, velocity_y, pitch, pitch_velocity as `f32` (what any
//!   MAVLink reader sees), `data[6..12]` and `data[13..19]` the rest of each `f64`, and
//!   `data[12]` = the sim's step index modulo 2^24.
//!
//! With disturbances the state is what the vehicle's sensors report, and the message carries
//! the simulator's ground truth too (as PX4 SITL publishes `vehicle_local_position_groundtruth`
//! beside the estimate), for logs and replays, never for control: `data[19..37]` the true state,
//! `data[37..43]` each motor's lagged command, `data[43..49]` the wind (x, y, m/s), `data[49..52]`
//! the step index, each `f64` as three terms in the layout above, and `data[52]` = 1 when the
//! block is there ([`GroundTruth`]).
//!
//! The rest: an `f64` is sent as three `f32`s, `high = f32(value)`, `middle = f32(value -
//! high)`, `low = value - high - middle`, whose sum is the `f64` again, bit for bit (three 24-bit
//! significands hold its 53 bits) for any value of magnitude above ~1e-23 (below, `low` falls
//! into `f32`'s subnormals, ~1e-45 absolute). So the autopilot acts on exactly the sim's state
//! and the sim flies exactly the autopilot's commands: a lockstep SITL flight is the offline one
//! (`trainer eval --start-state`), even for a sampling planner that turns 1e-15 into another
//! plan. An older peer that sends two terms (or one) has zeros in the others. The rest is used
//! only when the three are what `split` makes of their sum (each term below half a unit in the
//! last place of the one before): a client that puts other actuators in `controls[2..6]`
//! (PX4 sends up to 16) gets its first two flown as the `f32`s they are, the others ignored.

use mavlink::dialects::common::{DEBUG_FLOAT_ARRAY_DATA, HIL_ACTUATOR_CONTROLS_DATA, MavMessage};

/// The `DEBUG_FLOAT_ARRAY` name of the sim's state message.
pub const SIM_STATE_NAME: &str = "SIM_STATE";

/// `value` as `high + middle + low` (see the module docs).
fn split(value: f64) -> [f32; 3] {
    let high = value as f32;
    if !f64::from(high).is_finite() {
        // Infinite, NaN, or beyond f32's range: what an f32 reader makes of it, nothing more.
        return [high, 0.0, 0.0];
    }
    let rest = value - f64::from(high);
    let middle = rest as f32;
    [high, middle, (rest - f64::from(middle)) as f32]
}

fn join([high, middle, low]: [f32; 3]) -> f64 {
    let value = f64::from(high) + f64::from(middle) + f64::from(low);
    // `==`, not bits: a peer's -0.0 for the rest is still no rest.
    if split(value) == [high, middle, low] {
        value
    } else {
        // Not a split f64 (another sender's other values, or a NaN in the rest): the f32 alone.
        f64::from(high)
    }
}

/// What the simulator knows and the vehicle's sensors do not report (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruth {
    /// The true state, in the state's order.
    pub state: [f64; 6],
    /// Each motor's lagged command, fraction of full thrust.
    pub motors: [f64; 2],
    /// The wind, m/s (x, y).
    pub wind_mps: [f64; 2],
    /// The sim's step index.
    pub step_index: u64,
}

/// Where the ground-truth block starts in `data`, and its flag.
const TRUTH_AT: usize = 19;
const TRUTH_FLAG: usize = 52;

/// `values` as blocks of highs, middles and lows from `data[at]`.
fn put(data: &mut [f32; 58], at: usize, values: &[f64]) {
    let n = values.len();
    for (i, &value) in values.iter().enumerate() {
        let [high, middle, low] = split(value);
        data[at + i] = high;
        data[at + n + i] = middle;
        data[at + 2 * n + i] = low;
    }
}

fn get<const N: usize>(data: &[f32; 58], at: usize) -> [f64; N] {
    std::array::from_fn(|i| join([data[at + i], data[at + N + i], data[at + 2 * N + i]]))
}

/// The sim's state message for `time_usec`.
pub fn state_message(time_usec: u64, step_index: u64, state: &[f64; 6]) -> MavMessage {
    state_message_with_truth(time_usec, step_index, state, None)
}

/// [`state_message`] for a disturbed vehicle: `state` as its sensors report it, and the
/// ground truth beside it.
pub fn state_message_with_truth(
    time_usec: u64,
    step_index: u64,
    state: &[f64; 6],
    truth: Option<&GroundTruth>,
) -> MavMessage {
    let mut data = [0.0f32; 58];
    for (i, &value) in state.iter().enumerate() {
        let [high, middle, low] = split(value);
        data[i] = high;
        data[6 + i] = middle;
        data[13 + i] = low;
    }
    data[12] = (step_index % (1 << 24)) as f32;
    if let Some(truth) = truth {
        put(&mut data, TRUTH_AT, &truth.state);
        put(&mut data, TRUTH_AT + 18, &truth.motors);
        put(&mut data, TRUTH_AT + 24, &truth.wind_mps);
        put(&mut data, TRUTH_AT + 30, &[truth.step_index as f64]);
        data[TRUTH_FLAG] = 1.0;
    }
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
    let v = |i: usize| join([d.data[i], d.data[6 + i], d.data[13 + i]]);
    Some((d.time_usec, std::array::from_fn(v)))
}

/// The ground truth of a sim state message, if `message` is one that carries it.
pub fn parse_ground_truth(message: &MavMessage) -> Option<GroundTruth> {
    let MavMessage::DEBUG_FLOAT_ARRAY(d) = message else {
        return None;
    };
    if d.name.to_str().ok()? != SIM_STATE_NAME || d.data[TRUTH_FLAG] != 1.0 {
        return None;
    }
    let [step_index] = get::<1>(&d.data, TRUTH_AT + 30);
    Some(GroundTruth {
        state: get(&d.data, TRUTH_AT),
        motors: get(&d.data, TRUTH_AT + 18),
        wind_mps: get(&d.data, TRUTH_AT + 24),
        step_index: step_index as u64,
    })
}

/// The autopilot's actuator message answering the state at `time_usec`.
pub fn actuator_message(time_usec: u64, [left, right]: [f64; 2]) -> MavMessage {
    let mut controls = [0.0f32; 16];
    for (i, value) in [left, right].into_iter().enumerate() {
        let [high, middle, low] = split(value);
        controls[i] = high;
        controls[2 + i] = middle;
        controls[4 + i] = low;
    }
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
    let c = |i: usize| join([d.controls[i], d.controls[2 + i], d.controls[4 + i]]);
    Some((d.time_usec, [c(0), c(1)]))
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
    fn state_message_carries_the_f64_state_exactly() {
        let state = [
            0.123_456_789_012_345_6,
            -0.3,
            1e-9,
            -0.777_777_777_777,
            std::f64::consts::PI,
            -2.5,
        ];
        let message = over_the_wire(&state_message(1_230_000, 123, &state));
        let (time, decoded) = parse_state(&message).unwrap();
        assert_eq!(time, 1_230_000);
        assert_eq!(decoded.map(f64::to_bits), state.map(f64::to_bits));
    }

    #[test]
    fn the_ground_truth_rides_beside_the_state_exactly() {
        let state = [0.1, -0.2, 0.3, -0.4, 0.05, -0.06];
        let truth = GroundTruth {
            state: [0.123_456_789_012_3, -0.3, 1e-9, 0.7, -0.01, 2.5],
            motors: [0.512_345_678_9, 0.5],
            wind_mps: [0.1 + 1e-12, -0.03],
            step_index: 123_456_789,
        };
        let message = over_the_wire(&state_message_with_truth(1_000, 77, &state, Some(&truth)));
        assert_eq!(parse_state(&message), Some((1_000, state)));
        let decoded = parse_ground_truth(&message).unwrap();
        assert_eq!(decoded, truth);
        assert_eq!(
            decoded.state.map(f64::to_bits),
            truth.state.map(f64::to_bits)
        );
        // A calm sim's message has none.
        assert_eq!(
            parse_ground_truth(&over_the_wire(&state_message(0, 0, &state))),
            None
        );
    }

    #[test]
    fn actuators_carry_the_f64_thrusts_exactly() {
        for thrusts in [[0.25, 0.75], [0.1, 1.0 / 3.0], [0.499_999_999_999_9, 0.0]] {
            let message = over_the_wire(&actuator_message(10_000, thrusts));
            assert_eq!(parse_actuators(&message), Some((10_000, thrusts)));
        }
    }

    #[test]
    fn other_actuators_in_the_rest_are_ignored() {
        // A PX4-style sender: one value per actuator, no rest.
        let mut controls = [0.0f32; 16];
        controls[..6].copy_from_slice(&[0.25, 0.75, 0.5, 1.0, -1.0, 0.1]);
        let message = MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: 20_000,
            controls,
            ..Default::default()
        });
        assert_eq!(parse_actuators(&message), Some((20_000, [0.25, 0.75])));
        // Tiny values that could be a rest, but not the one `split` makes: still ignored.
        assert_eq!(join([0.25, 0.25 * f32::EPSILON, 0.0]), 0.25);
        assert_eq!(join([0.25, f32::NAN, 0.0]), 0.25);
        assert_eq!(join([0.25, -0.0, -0.0]), 0.25);
    }

    #[test]
    fn what_is_beyond_f32_is_what_an_f32_reader_sees() {
        for value in [f64::INFINITY, f64::NEG_INFINITY, 1e300] {
            assert_eq!(join(split(value)), value as f32 as f64);
        }
        assert!(join(split(f64::NAN)).is_nan());
    }

    proptest::proptest! {
        #[test]
        fn an_f64_is_three_f32s_bit_for_bit(
            magnitude in -23.0f64..30.0,
            mantissa in 1.0f64..10.0,
            negative: bool,
        ) {
            let value = if negative { -1.0 } else { 1.0 } * mantissa * 10f64.powf(magnitude);
            proptest::prop_assert_eq!(join(split(value)).to_bits(), value.to_bits());
        }
    }

    #[test]
    fn other_messages_are_neither() {
        let heartbeat = MavMessage::HEARTBEAT(Default::default());
        assert_eq!(parse_state(&heartbeat), None);
        assert_eq!(parse_actuators(&heartbeat), None);
    }
}
