//! Random GCS and sim traffic against the whole autopilot state machine.

use mavlink::dialects::common::{
    COMMAND_LONG_DATA, MISSION_CLEAR_ALL_DATA, MISSION_REQUEST_INT_DATA, MISSION_REQUEST_LIST_DATA,
    MISSION_SET_CURRENT_DATA, MavFrame,
};
use proptest::prelude::*;

use mavlink::dialects::common::{MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MavCmd};
use mavlink::{MavHeader, MavlinkVersion};
use sitl_link::{Frame, MavMessage};

use std::time::Instant;

use super::autopilot::Autopilot;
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

/// `message` as a GCS (system 255, component 190) sends it.
pub(super) fn frame(message: MavMessage) -> Frame {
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
        let fence = autopilot.config().geofence;
        for (step, event) in events.into_iter().enumerate() {
            apply(&mut autopilot, event, step as u64 + 1);
            for datagram in autopilot.gcs_mut().drain(0.0) {
                prop_assert!(!datagram.bytes.is_empty());
                prop_assert!(datagram.to.len() <= 1);
            }
            let mission = &autopilot.run().mission;
            prop_assert!(mission.is_empty() || autopilot.run().current < mission.len());
            for (i, item) in mission.items.iter().enumerate() {
                prop_assert_eq!(usize::from(item.item.seq), i);
                if let Some(w) = item.waypoint {
                    prop_assert!(fence.contains(w.target.x_m, w.target.y_m));
                }
            }
        }
    }
}
