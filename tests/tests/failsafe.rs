//! The GCS-lost failsafe: once a GCS has sent a HEARTBEAT, silence for `gcs_lost_secs` is
//! reported and either the mission goes on (default) or the vehicle holds. The timing itself
//! is pinned on the commander's explicit clock (autopilot/src/service/commander.rs); here the
//! wiring: never before a HEARTBEAT, and at the configured 0.5 s, not the default 5 s.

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

/// Sends the one GCS HEARTBEAT of the test, having checked that for three times
/// `gcs_lost_secs` of flight before it no loss was reported; then waits for the report and
/// checks when it came.
fn heartbeat_then_lost(gcs: &mut GcsClient, expected: &str) {
    let mut early = Vec::new();
    // Waiting out a span in which nothing may happen: there is no message to await.
    gcs.wait_for(Duration::from_millis(1_500), |m| {
        if let MavMessage::STATUSTEXT(t) = m {
            early.push(String::from_utf8_lossy(t.text.as_ref()).into_owned());
        }
        None::<()>
    });
    assert!(
        !early.iter().any(|t| t.contains("GCS lost")),
        "a loss before any GCS HEARTBEAT: {early:?}"
    );
    gcs_heartbeat(gcs);
    let sent = std::time::Instant::now();
    statustext(gcs, expected);
    let secs = sent.elapsed().as_secs_f64();
    // Not before the configured 0.5 s; well before the default 5 s (so the config was read),
    // with room for a loaded machine.
    assert!(
        (0.5..4.0).contains(&secs),
        "GCS lost reported {secs:.2} s after the last HEARTBEAT"
    );
}

fn mission_state(gcs: &mut GcsClient) -> MissionState {
    gcs.wait_for(WAIT, |m| match m {
        MavMessage::MISSION_CURRENT(c) => Some(c.mission_state),
        _ => None,
    })
    .unwrap()
}

/// The folder holding the config comes first: it must outlive the stack that reads it.
fn start(action: &str) -> (TestDir, Stack, GcsClient) {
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
    (dir, stack, gcs)
}

#[test]
fn gcs_lost_with_hold_pauses_the_mission() {
    let (_dir, _stack, mut gcs) = start("hold");
    fly_a_long_mission(&mut gcs);
    heartbeat_then_lost(&mut gcs, "GCS lost: holding position");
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
    let (_dir, _stack, mut gcs) = start("continue");
    fly_a_long_mission(&mut gcs);
    heartbeat_then_lost(&mut gcs, "GCS lost: continuing the mission");
    assert_eq!(mission_state(&mut gcs), MissionState::MISSION_STATE_ACTIVE);
}
