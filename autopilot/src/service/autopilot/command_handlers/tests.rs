//! Commands and modes, through the frames a GCS sends.

use crate::mission::RunState;
use mavlink::dialects::common::{COMMAND_INT_DATA, COMMAND_LONG_DATA, MavModeFlag, SET_MODE_DATA};
use policy::Heuristic;

use super::*;
use crate::service::traffic_tests::frame;
use crate::service::{AutopilotConfig, Options};

fn autopilot() -> Autopilot {
    let policy = Box::new(Heuristic::default());
    let peers = vec![Some("127.0.0.1:14550".parse().expect("an address"))];
    Autopilot::new(
        AutopilotConfig::default(),
        Options::default(),
        policy,
        peers,
        Instant::now(),
    )
}

fn send(autopilot: &mut Autopilot, message: MavMessage) {
    autopilot.on_gcs_frame(0, frame(message), Instant::now());
}

fn command(autopilot: &mut Autopilot, message: MavMessage) -> MavResult {
    send(autopilot, message);
    let ack = autopilot
        .gcs
        .pending()
        .iter()
        .rev()
        .find_map(|(_, m)| match m {
            MavMessage::COMMAND_ACK(a) => Some(a.result),
            _ => None,
        });
    ack.expect("a COMMAND_ACK")
}

fn statustexts(autopilot: &Autopilot) -> Vec<String> {
    autopilot
        .gcs
        .pending()
        .iter()
        .filter_map(|(_, m)| match m {
            MavMessage::STATUSTEXT(s) => Some(s.text.to_str().unwrap_or("").to_owned()),
            _ => None,
        })
        .collect()
}

fn set_mode(mode: FlightMode) -> MavMessage {
    MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: mode.custom_mode(),
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    })
}

fn reposition_int(frame: MavFrame, x: i32, y: i32, z: f32) -> MavMessage {
    MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        frame,
        x,
        y,
        z,
        param1: -1.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    })
}

#[test]
fn set_mode_return_flies_home_and_the_heartbeat_says_so() {
    let mut a = autopilot();
    a.state.x_m = 0.4;
    send(&mut a, set_mode(FlightMode::Return));
    assert_eq!(a.commander.mode(), FlightMode::Return);
    let MavMessage::HEARTBEAT(beat) = a.snapshot().heartbeat() else {
        panic!()
    };
    assert_eq!(beat.custom_mode, FlightMode::Return.custom_mode());
    assert_eq!(a.target(), Target::ORIGIN);
    // Hold from there: stop where the vehicle is, not at home.
    send(&mut a, set_mode(FlightMode::Hold));
    assert_eq!(a.commander.mode(), FlightMode::Hold);
    assert_eq!(a.target(), Target::new(0.4, 0.0));
}

#[test]
fn reposition_without_a_position_holds_here_and_with_one_goes_there() {
    let mut a = autopilot();
    a.state.x_m = -0.2;
    a.state.y_m = 0.1;
    let nan = f32::NAN;
    let pause = long(
        MavCmd::MAV_CMD_DO_REPOSITION,
        [-1.0, 0.0, 0.0, 0.0, nan, nan, nan],
    );
    assert_eq!(command(&mut a, pause), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(a.target(), Target::new(-0.2, 0.1));
    assert_eq!(a.commander.mode(), FlightMode::Hold);

    let home = a.config.home;
    let north = home.global_from_ned(NedVector::new(0.3, 0.0, 0.0));
    let there = reposition_int(
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        int::degrees_e7(north.latitude_deg),
        int::degrees_e7(home.longitude_deg),
        0.2,
    );
    assert_eq!(command(&mut a, there), MavResult::MAV_RESULT_ACCEPTED);
    let target = a.target();
    assert!(
        (target.x_m - 0.3).abs() < 0.012 && (target.y_m - 0.2).abs() < 1e-6,
        "{target:?}"
    );

    let outside = reposition_int(MavFrame::MAV_FRAME_LOCAL_NED, int::local_e4(2.0), 0, -0.1);
    assert_eq!(command(&mut a, outside), MavResult::MAV_RESULT_DENIED);
    assert!(statustexts(&a).concat().contains("outside the geofence"));
    assert_eq!(a.target(), target, "a refused reposition changes nothing");
}

#[test]
fn land_and_takeoff_modes_are_refused_with_the_reason() {
    let mut a = autopilot();
    let land = long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]);
    assert_eq!(command(&mut a, land), MavResult::MAV_RESULT_DENIED);
    let land_mode = MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: px_land(),
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    send(&mut a, land_mode);
    assert_eq!(a.commander.mode(), FlightMode::Hold, "unchanged");
    assert!(
        statustexts(&a)
            .iter()
            .filter(|t| t.contains("no ground"))
            .count()
            >= 2
    );
}

fn px_land() -> u32 {
    crate::service::commander::px4::custom_mode(
        crate::service::commander::px4::MAIN_AUTO,
        crate::service::commander::px4::SUB_AUTO_LAND,
    )
}

#[test]
fn takeoff_climbs_on_the_spot_to_its_altitude_or_the_parameter_and_holds() {
    let mut a = autopilot();
    a.state.x_m = 0.1;
    let takeoff = |altitude_amsl_m: f32| {
        long(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude_amsl_m],
        )
    };
    assert_eq!(
        command(&mut a, takeoff(f32::NAN)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        a.target(),
        Target::new(0.1, a.config.mission.takeoff_altitude_m)
    );
    let amsl = (a.config.home.altitude_amsl_m - 0.3) as f32;
    assert_eq!(
        command(&mut a, takeoff(amsl)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert!((a.target().y_m + 0.3).abs() < 1e-4, "{:?}", a.target());
    let too_high = (a.config.home.altitude_amsl_m + 5.0) as f32;
    assert_eq!(
        command(&mut a, takeoff(too_high)),
        MavResult::MAV_RESULT_DENIED
    );
    assert!(statustexts(&a).concat().contains("outside the geofence"));
}

/// COMMAND_LONG `command` with `params` to system 1, component 1.
fn long(command: MavCmd, params: [f32; 7]) -> MavMessage {
    let [param1, param2, param3, param4, param5, param6, param7] = params;
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command,
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// The actuator command the autopilot answers a sim state with.
fn thrusts_for(a: &mut Autopilot, time_usec: u64) -> [f64; 2] {
    let state = a.state;
    let message = a
        .on_sim_state(time_usec, state, true, Instant::now())
        .expect("an answer");
    sitl_link::parse_actuators(&message).expect("actuators").1
}

#[test]
fn forced_disarm_cuts_the_motors_and_arming_restores_them() {
    let mut a = autopilot();
    a.state.y_m = -0.2;
    let hover = thrusts_for(&mut a, 0);
    assert!(hover[0] > 0.5, "climbing back to home: {hover:?}");
    let disarm = |force| {
        long(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [0.0, force, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    };
    assert_eq!(command(&mut a, disarm(0.0)), MavResult::MAV_RESULT_DENIED);
    assert_eq!(thrusts_for(&mut a, 10_000), hover, "unforced: still flying");
    assert_eq!(
        command(&mut a, disarm(21196.0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(thrusts_for(&mut a, 20_000), [0.0, 0.0], "motors off");
    let MavMessage::HEARTBEAT(beat) = a.snapshot().heartbeat() else {
        panic!()
    };
    assert!(
        !beat
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
    );
    let arm = long(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    assert_eq!(command(&mut a, arm), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(thrusts_for(&mut a, 30_000), hover);
}

/// A two-waypoint mission uploaded through the mission protocol, as a GCS would.
fn upload(a: &mut Autopilot, points: &[(f64, f64)]) {
    use mavlink::dialects::common::MISSION_COUNT_DATA;
    send(
        a,
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: points.len() as u16,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        }),
    );
    for (seq, &(north, up)) in points.iter().enumerate() {
        send(
            a,
            MavMessage::MISSION_ITEM_INT(crate::mission::test_support::local_item(
                seq as u16, north, up,
            )),
        );
    }
}

#[test]
fn do_set_mode_to_loiter_and_posctl_pauses_the_mission_and_mission_resumes_it() {
    let mut a = autopilot();
    upload(&mut a, &[(0.3, 0.1), (-0.3, 0.1)]);
    assert_eq!(a.run.mission.len(), 2);
    assert_eq!(
        command(&mut a, long(MavCmd::MAV_CMD_MISSION_START, [0.0; 7])),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(a.run.state, RunState::Active);
    a.state.x_m = 0.1;
    let do_set_mode = |main: f32, sub: f32| {
        long(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, main, sub, 0.0, 0.0, 0.0, 0.0],
        )
    };
    // AUTO.LOITER: pause where the vehicle is.
    assert_eq!(
        command(&mut a, do_set_mode(4.0, 3.0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        (a.commander.mode(), a.run.state),
        (FlightMode::Hold, RunState::Paused)
    );
    assert_eq!(a.target(), Target::new(0.1, 0.0));
    // POSCTL (main mode 3): holding too, and the heartbeat says which.
    assert_eq!(
        command(&mut a, do_set_mode(3.0, 0.0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(a.commander.mode(), FlightMode::Position);
    let MavMessage::HEARTBEAT(beat) = a.snapshot().heartbeat() else {
        panic!()
    };
    assert_eq!(beat.custom_mode, FlightMode::Position.custom_mode());
    assert_eq!(a.target(), Target::new(0.1, 0.0));
    // AUTO.MISSION: on from the item it paused at.
    assert_eq!(
        command(&mut a, do_set_mode(4.0, 4.0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        (a.commander.mode(), a.run.state, a.run.current),
        (FlightMode::Mission, RunState::Active, 0)
    );
    assert!((a.target().x_m - 0.3).abs() < 1e-6);
}

#[test]
fn command_int_carries_commands_as_command_long_does() {
    let mut a = autopilot();
    upload(&mut a, &[(0.3, 0.1)]);
    let start = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        command: MavCmd::MAV_CMD_MISSION_START,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    assert_eq!(command(&mut a, start), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(a.run.state, RunState::Active);
    let loiter = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        command: MavCmd::MAV_CMD_DO_SET_MODE,
        param1: 1.0,
        param2: 4.0,
        param3: 3.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    assert_eq!(command(&mut a, loiter), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(a.run.state, RunState::Paused);
}

#[test]
fn the_configured_geofence_is_the_one_uploads_are_checked_against() {
    let policy = Box::new(Heuristic::default());
    let mut config = AutopilotConfig::from_toml_str("[geofence]\nx_max_m = 0.2\n").unwrap();
    config.mavlink.system_id = 1;
    let mut a = Autopilot::new(
        config,
        Options::default(),
        policy,
        vec![Some("127.0.0.1:14550".parse().expect("an address"))],
        Instant::now(),
    );
    upload(&mut a, &[(0.1, 0.1), (0.3, 0.1)]);
    assert!(a.run.mission.is_empty(), "0.3 m north is outside [.., 0.2]");
    assert!(
        statustexts(&a).concat().contains("outside geofence"),
        "{:?}",
        statustexts(&a)
    );
    upload(&mut a, &[(0.1, 0.1), (0.2, 0.1)]);
    assert_eq!(a.run.mission.len(), 2, "the fence's edge is inside");
}

/// A hot swap changes what is flown, not only what is said: after the new file is read, the
/// answer to the same state is the new policy's.
#[test]
fn a_swapped_policy_file_flies_from_the_next_state() {
    use policy::{HeuristicGains, Observation, Policy};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.json");
    let file =
        |gains: &str| format!(r#"{{"kind": "heuristic", "format_version": 1, "gains": {gains}}}"#);
    std::fs::write(
        &path,
        file(r#"{"ky": 1.0, "kx": 0.5, "abs_pitch_delta": 0.1, "abs_thrust_delta": 0.3}"#),
    )
    .unwrap();
    let t0 = Instant::now();
    let mut a = Autopilot::new(
        AutopilotConfig::default(),
        Options {
            policy_path: Some(path.clone()),
            ..Options::default()
        },
        Box::new(Heuristic::default()),
        vec![None],
        t0,
    );
    a.state.x_m = 0.2;
    a.state.y_m = -0.3;
    let before = thrusts_for(&mut a, 0);
    let gentle = HeuristicGains {
        ky: 0.5,
        kx: 0.5,
        abs_pitch_delta: 0.05,
        abs_thrust_delta: 0.1,
    };
    std::fs::write(
        &path,
        file(r#"{"ky": 0.5, "kx": 0.5, "abs_pitch_delta": 0.05, "abs_thrust_delta": 0.1}"#),
    )
    .unwrap();
    // Two looks at the file: one to see it changed, one to see it settled.
    for n in 1..=3 {
        a.tick(t0 + crate::service::POLICY_POLL * n);
    }
    assert_eq!(a.report.policy_swaps, 1);
    let after = thrusts_for(&mut a, 10_000);
    let target = a.target();
    let expected = Heuristic::new(gentle).unwrap().act(&Observation {
        state: a.state,
        target,
        upcoming: policy::observation::Upcoming::NONE,
        wind_mps: [0.0; 2],
        position_sigma_m: 0.0,
    });
    // The link carries the f64 thrusts exactly.
    assert_eq!(after, [expected.left, expected.right]);
    assert_ne!(after, before, "the two policies differ on this state");
}

/// A policy counting its resets, flying half thrust.
struct CountingResets(std::sync::Arc<std::sync::atomic::AtomicU32>);

impl policy::Policy for CountingResets {
    fn name(&self) -> &str {
        "counting"
    }
    fn reset(&mut self) {
        self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
    fn act(&mut self, _: &policy::Observation) -> vehicle_sim::Thrusts {
        vehicle_sim::Thrusts::HALF
    }
}

/// Decided and documented (ARCHITECTURE.md): a mission (re)start resets the policy, as
/// `trainer eval` does at a flight's start; pausing does not.
#[test]
fn the_policy_is_reset_when_a_mission_starts_or_resumes_and_only_then() {
    let resets = std::sync::Arc::new(std::sync::atomic::AtomicU32::new(0));
    let count = || resets.load(std::sync::atomic::Ordering::Relaxed);
    let mut a = Autopilot::new(
        AutopilotConfig::default(),
        Options::default(),
        Box::new(CountingResets(resets.clone())),
        vec![None],
        Instant::now(),
    );
    assert_eq!(count(), 0);
    assert_eq!(
        command(&mut a, long(MavCmd::MAV_CMD_MISSION_START, [0.0; 7])),
        MavResult::MAV_RESULT_DENIED,
        "no mission"
    );
    assert_eq!(count(), 0, "a refused start changes nothing");
    upload(&mut a, &[(0.3, 0.1)]);
    command(&mut a, long(MavCmd::MAV_CMD_MISSION_START, [0.0; 7]));
    assert_eq!(count(), 1);
    send(&mut a, set_mode(FlightMode::Hold));
    assert_eq!(count(), 1, "pausing keeps the memory");
    send(&mut a, set_mode(FlightMode::Mission));
    assert_eq!(count(), 2, "resuming starts afresh");
}
