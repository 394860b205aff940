//! Commands and modes, through the frames a GCS sends.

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
    assert_eq!(a.commander.mode, FlightMode::Return);
    let MavMessage::HEARTBEAT(beat) = a.snapshot().heartbeat() else {
        panic!()
    };
    assert_eq!(beat.custom_mode, FlightMode::Return.custom_mode());
    assert_eq!(a.target(), Target::ORIGIN);
    // Hold from there: stop where the vehicle is, not at home.
    send(&mut a, set_mode(FlightMode::Hold));
    assert_eq!(a.commander.mode, FlightMode::Hold);
    assert_eq!(a.target(), Target::new(0.4, 0.0));
}

#[test]
fn reposition_without_a_position_holds_here_and_with_one_goes_there() {
    let mut a = autopilot();
    a.state.x_m = -0.2;
    a.state.y_m = 0.1;
    let pause = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        param1: -1.0,
        param5: f32::NAN,
        param6: f32::NAN,
        param7: f32::NAN,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    assert_eq!(command(&mut a, pause), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(a.target(), Target::new(-0.2, 0.1));
    assert_eq!(a.commander.mode, FlightMode::Hold);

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
    let land = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_NAV_LAND,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    assert_eq!(command(&mut a, land), MavResult::MAV_RESULT_DENIED);
    let land_mode = MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: px_land(),
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    send(&mut a, land_mode);
    assert_eq!(a.commander.mode, FlightMode::Hold, "unchanged");
    assert!(
        statustexts(&a)
            .iter()
            .filter(|t| t.contains("no ground"))
            .count()
            >= 2
    );
}

fn px_land() -> u32 {
    super::super::commander::px4::custom_mode(
        super::super::commander::px4::MAIN_AUTO,
        super::super::commander::px4::SUB_AUTO_LAND,
    )
}

#[test]
fn takeoff_climbs_on_the_spot_to_its_altitude_or_the_parameter_and_holds() {
    let mut a = autopilot();
    a.state.x_m = 0.1;
    let takeoff = |altitude_amsl_m: f32| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_NAV_TAKEOFF,
            param7: altitude_amsl_m,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        })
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
