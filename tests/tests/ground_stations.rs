//! Ground stations as with PX4 SITL: the parameter protocol (pymavlink's params.py, MAVSDK's
//! param plugin), MAVSDK's health and actions, QGroundControl's connect sequence and its way of
//! starting, pausing and resuming a mission (SET_MODE, DO_REPOSITION), and fence plans that
//! never touch the mission.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]
#![allow(
    deprecated,
    reason = "QGroundControl's PX4 plugin still sends SET_MODE"
)]

use std::time::Duration;

use mavlink::dialects::common::{
    COMMAND_LONG_DATA, MISSION_CLEAR_ALL_DATA, MISSION_REQUEST_INT_DATA, MavCmd, MavMissionResult,
    MavMissionType, MavModeFlag, MavParamType, MavResult, PARAM_REQUEST_LIST_DATA, PARAM_SET_DATA,
    SET_MODE_DATA,
};
use sitl_link::MavMessage;
use sitl_tests::*;

const WAIT: Duration = Duration::from_secs(15);
const SCRIPT_TIMEOUT: Duration = Duration::from_secs(90);

/// PX4's custom mode of (main, sub), as HEARTBEAT and SET_MODE carry it.
fn custom_mode(main: u32, sub: u32) -> u32 {
    (main << 16) | (sub << 24)
}

const AUTO_LOITER: (u32, u32) = (4, 3);
const AUTO_MISSION: (u32, u32) = (4, 4);
const AUTO_RTL: (u32, u32) = (4, 5);

fn set_mode(gcs: &mut GcsClient, (main, sub): (u32, u32)) {
    gcs.send(&MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: custom_mode(main, sub),
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    }));
}

/// Waits for a HEARTBEAT in `mode`.
fn heartbeat_in(gcs: &mut GcsClient, (main, sub): (u32, u32)) {
    let wanted = custom_mode(main, sub);
    gcs.wait_for(WAIT, |m| match m {
        MavMessage::HEARTBEAT(h) if h.custom_mode == wanted => Some(()),
        _ => None,
    })
    .unwrap_or_else(|| panic!("no HEARTBEAT in mode {main}.{sub}"));
}

fn param_value(gcs: &mut GcsClient, name: &str) -> (f32, MavParamType) {
    gcs.wait_for(WAIT, |m| match m {
        MavMessage::PARAM_VALUE(v) if v.param_id.to_str().ok() == Some(name) => {
            Some((v.param_value, v.param_type))
        }
        _ => None,
    })
    .unwrap_or_else(|| panic!("no PARAM_VALUE of {name}"))
}

#[test]
fn mavsdk_reads_health_params_and_flies_its_actions() {
    let stack = Stack::start("heuristic", 1);
    let connect = format!("udpin://127.0.0.1:{}", stack.gcs_ports[0]);
    let out = test_script("mavsdk_gcs.py", &[&connect], SCRIPT_TIMEOUT);
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    for line in [
        "health_all_ok True",
        "armable True",
        "global_position_ok True",
        "home_position_ok True",
        "calibrated True",
        "params 16",
        "NAV_ACC_RAD 0.200",
        "MIS_TAKEOFF_ALT 0.300",
        "takeoff accepted",
        "rtl RETURN_TO_LAUNCH",
        "hold HOLD",
        "pause HOLD",
    ] {
        assert!(text.lines().any(|l| l == line), "{line:?} missing:\n{text}");
    }
}

#[test]
fn a_parameter_set_with_pymavlink_changes_the_radius_the_next_waypoint_is_reached_with() {
    let stack = Stack::start("heuristic", 1);
    let connect = stack.connect(0);
    let list = script("params.py", &["--connect", &connect], SCRIPT_TIMEOUT);
    let text = stdout(&list);
    assert!(list.status.success(), "{}", describe(&list));
    assert!(text.starts_with("count 16\n"), "{text}");
    // The count line and one line per announced parameter.
    assert_eq!(text.lines().count(), 17, "{text}");
    for line in [
        "NAV_ACC_RAD = 0.1",
        "SYS_AUTOSTART = 0",
        "L2F_TLM_INT_MS = 100",
    ] {
        assert!(text.lines().any(|l| l == line), "{line:?} missing: {text}");
    }
    for (value, why) in [("9", "outside"), ("nan", "not a number")] {
        let refused = script(
            "params.py",
            &["--connect", &connect, "NAV_ACC_RAD", value],
            SCRIPT_TIMEOUT,
        );
        assert_eq!(refused.status.code(), Some(2), "{}", describe(&refused));
        assert!(stdout(&refused).contains(why), "{}", describe(&refused));
    }
    let set = script(
        "params.py",
        &["--connect", &connect, "NAV_ACC_RAD", "0.3"],
        SCRIPT_TIMEOUT,
    );
    assert!(set.status.success(), "{}", describe(&set));
    assert_eq!(stdout(&set).trim(), "NAV_ACC_RAD = 0.3");

    // A waypoint 0.25 m away without its own radius (param2 0): within the new 0.3 m at once.
    let dir = temp_dir("params-radius");
    let csv = waypoints_csv(&dir, "near.csv", &[(0.25, 0.0)]);
    let out = upload(
        &connect,
        &csv,
        &["--radius", "0", "--timeout", "30"],
        SCRIPT_TIMEOUT,
    );
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    let elapsed: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("reached seq=0 t="))
        .and_then(|rest| rest.split_once("(+")?.1.strip_suffix("s)")?.parse().ok())
        .unwrap_or_else(|| panic!("no reached line: {text}"));
    assert!(
        elapsed <= 0.05,
        "reached {elapsed} s after the start: {text}"
    );
}

#[test]
fn bad_param_sets_change_nothing_and_are_answered_with_the_current_value() {
    let stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    let set = |gcs: &mut GcsClient, name: &str, value: f32, param_type| {
        gcs.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type,
        }));
    };
    let real = MavParamType::MAV_PARAM_TYPE_REAL32;
    // The wrong type, NaN, out of range: the current value comes back, with the reason.
    for (value, param_type, why) in [
        (0.2, MavParamType::MAV_PARAM_TYPE_INT32, "type"),
        (f32::NAN, real, "not a number"),
        (-3.0, real, "outside"),
    ] {
        set(&mut gcs, "NAV_ACC_RAD", value, param_type);
        // The reason first, then the unchanged value.
        let text = gcs.statustext_starting("NAV_ACC_RAD not set", WAIT);
        assert!(text.contains(why), "{text}");
        assert_eq!(param_value(&mut gcs, "NAV_ACC_RAD"), (0.1, real));
    }
    set(&mut gcs, "NO_SUCH_PARAM", 1.0, real);
    gcs.statustext_starting("Parameter \"NO_SUCH_PARAM\" unknown", WAIT);
    gcs.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    assert_eq!(
        param_value(&mut gcs, "NAV_ACC_RAD"),
        (0.1, real),
        "still the default"
    );
}

#[test]
fn qgroundcontrol_connects_starts_pauses_and_resumes_a_mission() {
    // Real time: a mission flown in lockstep ends before the next 1 Hz HEARTBEAT could show it.
    let stack = Stack::builder("heuristic")
        .sim_args(&["--realtime"])
        .start();
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    // QGroundControl's connect sequence: AUTOPILOT_VERSION, every parameter, the mission.
    gcs.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
        param1: 148.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }));
    let version = gcs
        .wait_for(WAIT, |m| match m {
            MavMessage::AUTOPILOT_VERSION(v) => Some(v.flight_sw_version),
            _ => None,
        })
        .unwrap();
    assert!(
        version >> 8 >= (1 << 16) | (4 << 8) | 1,
        "PX4 >= 1.4.1: {version:#x}"
    );
    gcs.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    param_value(&mut gcs, "SYS_AUTOSTART");
    let far = [(0.6, 0.3), (-0.6, -0.3), (0.6, -0.3), (-0.6, 0.3)];
    assert_eq!(
        gcs.upload_mission(&far, WAIT),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    // ... and the mission download QGroundControl does on connect.
    let count = gcs.mission_count(WAIT);
    assert_eq!(count, 4);
    for seq in 0..count {
        gcs.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }));
        let item = gcs
            .wait_for(WAIT, |m| match m {
                MavMessage::MISSION_ITEM_INT(i) => Some((i.seq, i.x)),
                _ => None,
            })
            .unwrap();
        let north_m = far[usize::from(seq)].0;
        assert_eq!(item, (seq, sitl_link::frames::int::local_e4(north_m)));
    }

    // Start (SET_MODE AUTO.MISSION), pause (DO_REPOSITION without a position), resume.
    set_mode(&mut gcs, AUTO_MISSION);
    heartbeat_in(&mut gcs, AUTO_MISSION);
    let nan = f32::NAN;
    assert_eq!(
        gcs.command(
            MavCmd::MAV_CMD_DO_REPOSITION,
            [-1.0, 1.0, 0.0, nan, nan, nan, nan],
            WAIT
        ),
        MavResult::MAV_RESULT_ACCEPTED
    );
    heartbeat_in(&mut gcs, AUTO_LOITER);
    set_mode(&mut gcs, AUTO_MISSION);
    heartbeat_in(&mut gcs, AUTO_MISSION);
    gcs.wait_for(WAIT, |m| match m {
        MavMessage::MISSION_ITEM_REACHED(r) if r.seq == 0 => Some(()),
        _ => None,
    })
    .expect("the resumed mission reaches its first waypoint");
    // Return: fly home in AUTO.RTL.
    set_mode(&mut gcs, AUTO_RTL);
    gcs.statustext_starting("Returning home", WAIT);
    heartbeat_in(&mut gcs, AUTO_RTL);
}

#[test]
fn a_fence_clear_leaves_the_mission_intact() {
    let stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    let points = [(0.2, 0.1), (-0.2, 0.1), (0.0, -0.1)];
    assert_eq!(
        gcs.upload_mission(&points, WAIT),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    for plan in [
        MavMissionType::MAV_MISSION_TYPE_FENCE,
        MavMissionType::MAV_MISSION_TYPE_RALLY,
    ] {
        gcs.send(&MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: plan,
        }));
        let ack = gcs
            .wait_for(WAIT, |m| match m {
                MavMessage::MISSION_ACK(a) => Some((a.mavtype, a.mission_type)),
                _ => None,
            })
            .unwrap();
        assert_eq!(ack, (MavMissionResult::MAV_MISSION_ACCEPTED, plan));
    }
    let count = gcs.mission_count(WAIT);
    assert_eq!(count, 3, "the mission is intact");
}
