//! Protocol-level checks of the real binaries with a Rust MAVLink client: what MAVSDK and
//! QGroundControl rely on, and what bad input must not break.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

use mavlink::dialects::common::{
    COMMAND_LONG_DATA, MavAutopilot, MavCmd, MavModeFlag, MavProtocolCapability, MavResult,
};
use sitl_link::{self as link, MavMessage};
use sitl_tests::*;
use vehicle_sim::Thrusts;

const WAIT: Duration = Duration::from_secs(5);

fn command(command: MavCmd, params: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        param5: params[4],
        param6: params[5],
        param7: params[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

fn ack_for(client: &mut GcsClient, wanted: MavCmd) -> MavResult {
    client
        .wait_for(WAIT, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == wanted => Some(a.result),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no COMMAND_ACK for {wanted:?}"))
}

#[test]
fn heartbeat_commands_and_capabilities_are_what_mavsdk_needs() {
    let stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    let heartbeat = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .expect("a heartbeat");
    assert_eq!(heartbeat.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert!(
        heartbeat
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        "starts armed"
    );
    assert_eq!(heartbeat.custom_mode, (4 << 16) | (3 << 24), "AUTO.LOITER");

    gcs.send(&command(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [
            148.0,
            f32::NAN,
            f32::NAN,
            f32::NAN,
            f32::NAN,
            f32::NAN,
            f32::NAN,
        ],
    ));
    let capabilities = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::AUTOPILOT_VERSION(v) => Some(v.capabilities),
            _ => None,
        })
        .expect("AUTOPILOT_VERSION");
    assert!(capabilities.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT));
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_REQUEST_MESSAGE),
        MavResult::MAV_RESULT_ACCEPTED
    );

    gcs.send(&command(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM),
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.send(&command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]));
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM),
        MavResult::MAV_RESULT_DENIED,
        "no disarm in the air"
    );
    gcs.send(&command(
        MavCmd::MAV_CMD_DO_FLIGHTTERMINATION,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_DO_FLIGHTTERMINATION),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    gcs.send(&command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7]));
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_MISSION_START),
        MavResult::MAV_RESULT_DENIED,
        "no mission"
    );

    // SET_MESSAGE_INTERVAL: stop ATTITUDE, and it stops.
    gcs.send(&command(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [30.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let attitude = gcs.wait_for(Duration::from_millis(600), |m| {
        matches!(m, MavMessage::ATTITUDE(_)).then_some(())
    });
    assert!(
        attitude.is_none(),
        "ATTITUDE still streaming after interval -1"
    );
    assert!(
        gcs.wait_for(WAIT, |m| matches!(m, MavMessage::LOCAL_POSITION_NED(_))
            .then_some(()))
            .is_some(),
        "the other streams go on"
    );
}

#[test]
fn clear_and_set_current_answer_as_documented() {
    let stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    gcs.send(&MavMessage::MISSION_CLEAR_ALL(
        mavlink::dialects::common::MISSION_CLEAR_ALL_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: mavlink::dialects::common::MavMissionType::MAV_MISSION_TYPE_MISSION,
        },
    ));
    let result = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::MISSION_ACK(a) => Some(a.mavtype),
            _ => None,
        })
        .expect("MISSION_ACK for MISSION_CLEAR_ALL");
    assert_eq!(
        result,
        mavlink::dialects::common::MavMissionResult::MAV_MISSION_ACCEPTED
    );
    #[allow(deprecated, reason = "clients still send MISSION_SET_CURRENT")]
    gcs.send(&MavMessage::MISSION_SET_CURRENT(
        mavlink::dialects::common::MISSION_SET_CURRENT_DATA {
            seq: 5,
            target_system: 1,
            target_component: 1,
        },
    ));
    let text = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::STATUSTEXT(s) => {
                let text = s.text.to_str().unwrap_or("").to_owned();
                text.starts_with("Set current").then_some(text)
            }
            _ => None,
        })
        .expect("a STATUSTEXT about the refused set-current");
    assert!(
        text.starts_with("Set current 5 refused: mission has 0 items"),
        "{text}"
    );
}

#[test]
fn garbage_on_the_gcs_link_is_counted_and_the_link_keeps_working() {
    let dir = temp_dir("garbage-log");
    let log = dir.join("autopilot.log");
    let stack = Stack::builder("heuristic").log(&log).start();
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    let good = gcs.encode(&command(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0x55;
    for datagram in [
        vec![0u8; 300],
        vec![0xFD, 0x09],
        bad_crc,
        b"hello".to_vec(),
        good[..good.len() - 4].to_vec(),
    ] {
        gcs.send_raw(&datagram);
    }
    gcs.send_raw(&good);
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let errors = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::SYS_STATUS(s) if s.errors_comm > 0 => Some(s.errors_comm),
            _ => None,
        })
        .expect("SYS_STATUS counts the bad frames");
    assert!(errors >= 4, "errors_comm {errors}");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        text.contains("bad frames refused"),
        "no log line about the bad frames:\n{text}"
    );
}

#[test]
fn garbage_on_the_autopilots_sim_link_changes_nothing() {
    // This test is the simulator: it learns the autopilot's sim-link port from its heartbeat.
    let sim = local_socket(0);
    let state = temp_dir("garbage-state");
    let _autopilot = Guard(
        std::process::Command::new(bin("autopilot"))
            .args(state_dir_args(&state))
            .args(["--sim", &format!("udpout:{}", sim.local_addr().unwrap())])
            .args(["--gcs", &format!("udpout:127.0.0.1:{}", free_udp_port())])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut buffer = [0u8; 2048];
    let mut stats = link::DecodeStats::default();
    let mut receive = |wanted: fn(&MavMessage) -> bool| loop {
        let (n, from) = receive_any(&sim, &mut buffer);
        if link::decode_datagram(&buffer[..n], &mut stats)
            .iter()
            .any(|f| wanted(&f.message))
        {
            return from;
        }
    };
    let autopilot = receive(|m| matches!(m, MavMessage::HEARTBEAT(_)));
    let header = mavlink::MavHeader {
        system_id: 1,
        component_id: 25,
        sequence: 0,
    };
    let state = |t| {
        link::encode(
            mavlink::MavlinkVersion::V2,
            header,
            &link::state_message(t, t / 10_000, &vehicle_sim::State::START.to_array()),
        )
    };
    let mut bad_crc = state(10_000);
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0xAA;
    for garbage in [
        vec![0xFFu8; 1000],
        bad_crc,
        state(20_000)[..12].to_vec(),
        b"\xFE\x05garbage".to_vec(),
    ] {
        sim.send_to(&garbage, autopilot).unwrap();
    }
    // A good state is still answered with the actuator command for exactly that time.
    sim.send_to(&state(30_000), autopilot).unwrap();
    let answered = loop {
        let (n, _) = receive_any(&sim, &mut buffer);
        let frames = link::decode_datagram(&buffer[..n], &mut stats);
        if let Some((t, thrusts)) = frames
            .iter()
            .find_map(|f| link::parse_actuators(&f.message))
        {
            break (t, thrusts);
        }
    };
    assert_eq!(answered.0, 30_000);
    assert!(answered.1.iter().all(|t| t.is_finite()));
}

#[test]
fn vehicle_sim_clamps_bad_commands_and_answers_stale_ones() {
    let stack = Stack::start("heuristic", 1);
    drop(stack.autopilot);
    // Talk to the sim directly, as an autopilot would.
    let mut sim = SimClient::new(stack.sim_port);
    let mut exchange = |message: &MavMessage| sim.exchange(message);
    // The autopilot of the stack is gone, but the sim may have stepped while it lived.
    let (t0, before) = exchange(&MavMessage::HEARTBEAT(Default::default()));
    let (t1, state) = exchange(&SimClient::actuators(t0, Thrusts::new(f64::NAN, 7.0)));
    assert_eq!(t1, t0 + 10_000, "one step of 10 ms");
    // NaN reads as no thrust and 7 as full: the step flown is exactly that one (to the
    // link's f32-pair encoding), and not what the half thrust it replaced would have flown.
    let model = vehicle_sim::ModelParams::default();
    let clamped = vehicle_sim::step(&model, &before, Thrusts::new(0.0, 1.0));
    let distance = |a: &vehicle_sim::State, b: &vehicle_sim::State| {
        a.to_array()
            .iter()
            .zip(b.to_array())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    assert!(
        distance(&state, &clamped) < 1e-12,
        "NaN and 7.0 flown as 0 and 1: {state:?} vs {clamped:?}"
    );
    let half = vehicle_sim::step(&model, &before, Thrusts::HALF);
    assert!(
        distance(&half, &clamped) > 1e-6,
        "the check can tell them apart"
    );
    let (t_stale, _) = exchange(&SimClient::actuators(t0, Thrusts::HALF));
    assert_eq!(
        t_stale, t1,
        "a stale command gets the current state, no step"
    );
}

/// At the real binaries: an item the vehicle cannot fly (DO_CHANGE_SPEED) is stored and
/// skipped in flight, and a mission over the 1000-item limit is refused with NO_SPACE without
/// touching the stored one.
#[test]
fn non_waypoint_items_are_skipped_and_too_long_missions_refused() {
    use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavMissionResult};
    let stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    let speed = MISSION_ITEM_INT_DATA {
        command: MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        param2: 2.0,
        ..Default::default()
    };
    let items = [waypoint_item(0.2, 0.1), speed, waypoint_item(-0.1, 0.1)];
    assert_eq!(
        gcs.upload_items(&items, 3, WAIT),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(
        gcs.upload_items(&items, 1001, WAIT),
        MavMissionResult::MAV_MISSION_NO_SPACE
    );
    let stored = gcs.download_mission(WAIT);
    assert_eq!(stored.len(), 3, "the refused upload changed nothing");
    assert_eq!(stored[1].command, MavCmd::MAV_CMD_DO_CHANGE_SPEED);

    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7], WAIT),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let mut reached = Vec::new();
    let mut currents = Vec::new();
    gcs.wait_for(Duration::from_secs(60), |m| {
        match m {
            MavMessage::MISSION_ITEM_REACHED(r) => reached.push(r.seq),
            MavMessage::MISSION_CURRENT(c) if currents.last() != Some(&c.seq) => {
                currents.push(c.seq)
            }
            _ => {}
        }
        (reached.len() == 2).then_some(())
    })
    .unwrap_or_else(|| panic!("reached {reached:?}, current {currents:?}"));
    assert_eq!(reached, [0, 2], "item 1 is skipped, not reached");
    assert!(currents.contains(&2), "{currents:?}");
}

/// How many messages `kind` picks out arrive in `window` of wall time.
fn count_for(gcs: &mut GcsClient, window: Duration, kind: fn(&MavMessage) -> bool) -> u32 {
    let mut count = 0;
    // Counting what arrives in a span of wall time: the span is the measurement.
    gcs.wait_for(window, |m| {
        if kind(m) {
            count += 1;
        }
        None::<()>
    });
    count
}

/// The telemetry rates at the real binaries (wall clock, as PX4 streams): LOCAL_POSITION_NED
/// at 10 Hz and HEARTBEAT at 1 Hz by default, LOCAL_POSITION_NED at 50 Hz once asked for with
/// SET_MESSAGE_INTERVAL. A loaded machine may deliver fewer (down to 60% here), never more.
#[test]
fn telemetry_streams_at_its_rates_and_set_message_interval_changes_them() {
    let stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    let position = |m: &MavMessage| matches!(m, MavMessage::LOCAL_POSITION_NED(_));
    let heartbeat = |m: &MavMessage| matches!(m, MavMessage::HEARTBEAT(_));
    let positions = count_for(&mut gcs, Duration::from_secs(2), position);
    assert!(
        (12..=21).contains(&positions),
        "{positions} positions in 2 s"
    );
    let beats = count_for(&mut gcs, Duration::from_secs(2), heartbeat);
    assert!((1..=3).contains(&beats), "{beats} heartbeats in 2 s");

    gcs.send(&command(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [32.0, 20_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert_eq!(
        ack_for(&mut gcs, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let fast = count_for(&mut gcs, Duration::from_secs(1), position);
    assert!(
        (30..=52).contains(&fast),
        "{fast} positions in 1 s at 50 Hz"
    );
}
