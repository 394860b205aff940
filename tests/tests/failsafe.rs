//! The GCS-lost failsafe: once a GCS has sent a HEARTBEAT, silence for `gcs_lost_secs` is
//! reported and either the mission goes on (default) or the vehicle holds.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

mod util;

use std::time::Duration;

use mavlink::dialects::common::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MavAutopilot,
    MavCmd, MavFrame, MavMissionResult, MavResult, MavType, MissionState,
};
use util::*;
use vehicle_sim::link::MavMessage;

const WAIT: Duration = Duration::from_secs(10);

fn item(seq: u16, north_m: f64, up_m: f64) -> MavMessage {
    MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
        seq,
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        frame: MavFrame::MAV_FRAME_LOCAL_NED,
        x: (north_m * 1e4) as i32,
        z: -up_m as f32,
        target_system: 1,
        target_component: 1,
        autocontinue: 1,
        ..Default::default()
    })
}

/// Uploads two far-apart waypoints and starts the mission, without any HEARTBEAT (so the
/// failsafe is not armed yet).
fn fly_a_long_mission(gcs: &mut GcsClient) {
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    gcs.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 2,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }));
    let points = [(0.6, 0.35), (-0.6, -0.35)];
    loop {
        let next = gcs
            .wait_for(WAIT, |m| match m {
                MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
                MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
                _ => None,
            })
            .expect("upload answered");
        match next {
            Ok(seq) => {
                let (x, y) = points[usize::from(seq)];
                gcs.send(&item(seq, x, y));
            }
            Err(result) => {
                assert_eq!(result, MavMissionResult::MAV_MISSION_ACCEPTED);
                break;
            }
        }
    }
    gcs.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_MISSION_START,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }));
    let result = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_MISSION_START => {
                Some(a.result)
            }
            _ => None,
        })
        .unwrap();
    assert_eq!(result, MavResult::MAV_RESULT_ACCEPTED);
}

fn gcs_heartbeat(gcs: &mut GcsClient) {
    gcs.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..Default::default()
    }));
}

fn statustext(gcs: &mut GcsClient, prefix: &str) {
    gcs.statustext_starting(prefix, WAIT);
}

fn mission_state(gcs: &mut GcsClient) -> MissionState {
    gcs.wait_for(WAIT, |m| match m {
        MavMessage::MISSION_CURRENT(c) => Some(c.mission_state),
        _ => None,
    })
    .unwrap()
}

fn start(action: &str) -> (Stack, GcsClient) {
    let dir = temp_dir(&format!("failsafe-{action}"));
    let config = dir.join("autopilot.toml");
    std::fs::write(
        &config,
        format!("[failsafe]\ngcs_lost_secs = 0.5\ngcs_lost_action = \"{action}\"\n"),
    )
    .unwrap();
    let stack = Stack::start_full(
        &shipped_policy("neural"),
        1,
        &["--realtime"],
        &["--config", config.to_str().unwrap()],
    );
    let gcs = GcsClient::listen(stack.gcs_ports[0]);
    (stack, gcs)
}

#[test]
fn gcs_lost_with_hold_pauses_the_mission() {
    let (_stack, mut gcs) = start("hold");
    fly_a_long_mission(&mut gcs);
    gcs_heartbeat(&mut gcs);
    statustext(&mut gcs, "GCS lost: holding position");
    assert_eq!(mission_state(&mut gcs), MissionState::MISSION_STATE_PAUSED);
    let mode = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.custom_mode),
            _ => None,
        })
        .unwrap();
    assert_eq!(mode, (4 << 16) | (3 << 24), "AUTO.LOITER");
    gcs_heartbeat(&mut gcs);
    statustext(&mut gcs, "GCS regained");
}

#[test]
fn gcs_lost_by_default_continues_the_mission() {
    let (_stack, mut gcs) = start("continue");
    fly_a_long_mission(&mut gcs);
    gcs_heartbeat(&mut gcs);
    statustext(&mut gcs, "GCS lost: continuing the mission");
    assert_eq!(mission_state(&mut gcs), MissionState::MISSION_STATE_ACTIVE);
}
