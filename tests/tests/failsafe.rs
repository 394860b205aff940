//! The GCS-lost failsafe: once a GCS has sent a HEARTBEAT, silence for `gcs_lost_secs` is
//! reported and either the mission goes on (default) or the vehicle holds.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

use mavlink::dialects::common::{
    HEARTBEAT_DATA, MavAutopilot, MavCmd, MavMissionResult, MavResult, MavType, MissionState,
};
use sitl_link::MavMessage;
use sitl_tests::*;

const WAIT: Duration = Duration::from_secs(10);

/// Uploads two far-apart waypoints and starts the mission, without any HEARTBEAT (so the
/// failsafe is not armed yet).
fn fly_a_long_mission(gcs: &mut GcsClient) {
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    assert_eq!(
        gcs.upload_mission(&[(0.6, 0.35), (-0.6, -0.35)], WAIT),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7], WAIT),
        MavResult::MAV_RESULT_ACCEPTED
    );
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
    let stack = Stack::builder(&shipped_policy("neural"))
        .sim_args(&["--realtime"])
        .autopilot_args(&["--config", config.to_str().unwrap()])
        .start();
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
