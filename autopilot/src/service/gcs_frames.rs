//! What a GCS frame does: a HEARTBEAT feeds the GCS-lost failsafe, COMMAND_LONG / COMMAND_INT
//! are run and answered with a COMMAND_ACK (what has no meaning here is UNSUPPORTED), and the
//! MISSION_* protocol goes to the mission link, whose outputs are applied here.

#![allow(
    deprecated,
    reason = "clients still send REQUEST_AUTOPILOT_CAPABILITIES, GET_HOME_POSITION and frame 6"
)]

use std::time::Instant;

use mavlink::Message;
use mavlink::dialects::common::{COMMAND_ACK_DATA, MavCmd, MavFrame, MavResult, MavSeverity};
use sitl_link::frames::{Home, NedVector, int, sim_from_ned};
use sitl_link::{Frame, MavMessage};
use vehicle_sim::Target;

use super::COMPONENT_ID;
use super::autopilot::Autopilot;
use super::commander::{FlightMode, ModeRequest};
use super::gcs::Dest;
use super::mission_link::MissionOutput;
use super::params;
use super::telemetry::{self, ids};
use crate::mission::{Mission, PLANE_TOLERANCE_M, Peer, RunState};

/// A command's position fields: COMMAND_INT's integers in their frame, or COMMAND_LONG's floats
/// (degrees and metres above mean sea level, as PX4 reads them; f32 degrees are only good to
/// ~0.4 m, so precise go-tos use COMMAND_INT).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Position {
    Long {
        latitude_deg: f32,
        longitude_deg: f32,
        altitude_amsl_m: f32,
    },
    Int {
        frame: MavFrame,
        x: i32,
        y: i32,
        z: f32,
    },
}

impl Position {
    /// The point on the sim plane: `None` when no position is given (NaN, or INT32_MAX in
    /// COMMAND_INT), an error when it is off the plane or in a frame not understood.
    fn to_sim(self, home: &Home) -> Option<Result<Target, String>> {
        let ned = match self {
            Position::Long {
                latitude_deg,
                longitude_deg,
                altitude_amsl_m,
            } => {
                if !(latitude_deg.is_finite() && longitude_deg.is_finite()) {
                    return None;
                }
                let up_m = if altitude_amsl_m.is_finite() {
                    f64::from(altitude_amsl_m) - home.altitude_amsl_m
                } else {
                    0.0
                };
                home.ned_from_global_relative(
                    f64::from(latitude_deg),
                    f64::from(longitude_deg),
                    up_m,
                )
            }
            Position::Int { x, y, .. } if x == i32::MAX || y == i32::MAX => return None,
            Position::Int { frame, x, y, z } => match frame {
                MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => home
                    .ned_from_global_relative(
                        int::degrees_from_e7(x),
                        int::degrees_from_e7(y),
                        f64::from(z) - home.altitude_amsl_m,
                    ),
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
                | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => home.ned_from_global_relative(
                    int::degrees_from_e7(x),
                    int::degrees_from_e7(y),
                    f64::from(z),
                ),
                MavFrame::MAV_FRAME_LOCAL_NED => {
                    NedVector::new(int::local_from_e4(x), int::local_from_e4(y), f64::from(z))
                }
                other => return Some(Err(format!("frame {other:?} not understood"))),
            },
        };
        if !(ned.x.is_finite() && ned.z.is_finite()) {
            return Some(Err("position is not a number".into()));
        }
        if ned.y.abs() > PLANE_TOLERANCE_M {
            return Some(Err(format!("{:.2} m east, off the 2D plane", ned.y)));
        }
        let sim = sim_from_ned(ned);
        Some(Ok(Target::new(sim.x, sim.y)))
    }
}

impl Autopilot {
    fn addressed_to_us(&self, message: &MavMessage) -> bool {
        let system_ok = message
            .target_system_id()
            .is_none_or(|s| s == 0 || s == self.system_id);
        let component_ok = message
            .target_component_id()
            .is_none_or(|c| c == 0 || c == COMPONENT_ID);
        system_ok && component_ok
    }

    /// One frame from GCS link `link` (already through signing).
    pub fn on_gcs_frame(&mut self, link: usize, frame: Frame, now: Instant) {
        if !self.addressed_to_us(&frame.message) {
            return;
        }
        let peer = Peer {
            system_id: frame.header.system_id as u8,
            component_id: frame.header.component_id,
        };
        match &frame.message {
            MavMessage::HEARTBEAT(_) => {
                if let Some(event) = self.commander.on_gcs_heartbeat(now) {
                    self.announce(event);
                }
            }
            MavMessage::COMMAND_LONG(c) => {
                let params = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                let position = Position::Long {
                    latitude_deg: c.param5,
                    longitude_deg: c.param6,
                    altitude_amsl_m: c.param7,
                };
                let result = self.on_command(link, c.command, params, position, now);
                self.ack_command(link, peer, c.command, result);
            }
            MavMessage::COMMAND_INT(c) => {
                let params = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                let position = Position::Int {
                    frame: c.frame,
                    x: c.x,
                    y: c.y,
                    z: c.z,
                };
                let result = self.on_command(link, c.command, params, position, now);
                self.ack_command(link, peer, c.command, result);
            }
            MavMessage::PARAM_REQUEST_LIST(_) => {
                for index in 0..params::PARAMS.len() {
                    let value = params::value_message(&self.config, index);
                    self.gcs.push(Dest::Link(link), value);
                }
            }
            MavMessage::PARAM_REQUEST_READ(r) => {
                // By index, or by name when the index is -1; an unknown one gets no answer.
                let index = match usize::try_from(r.param_index) {
                    Ok(index) => Some(index).filter(|&i| i < params::PARAMS.len()),
                    Err(_) => r.param_id.to_str().ok().and_then(params::find),
                };
                if let Some(index) = index {
                    let value = params::value_message(&self.config, index);
                    self.gcs.push(Dest::Link(link), value);
                }
            }
            MavMessage::PARAM_SET(p) => {
                let name = p.param_id.to_str().unwrap_or("").to_owned();
                let outcome = params::set(&mut self.config, &name, p.param_value, p.param_type);
                match outcome.refusal {
                    Some((severity, text)) => self.status(severity, &text),
                    None => self.save_params(),
                }
                // Every link hears the value now (as PX4 does), changed or not.
                if let Some(answer) = outcome.answer {
                    self.gcs.push(Dest::All, answer);
                }
            }
            MavMessage::SET_MODE(m) => {
                // QGroundControl's way to change modes: no ACK, the next HEARTBEAT tells.
                self.set_mode(ModeRequest::from_set_mode(
                    m.base_mode.bits(),
                    m.custom_mode,
                ));
            }
            message => {
                let now_ms = self.now_ms(now);
                if let Some(out) = self
                    .mission_link
                    .handle(link, peer, message, &self.run, now_ms)
                {
                    self.apply_mission(out);
                }
            }
        }
    }

    pub fn apply_mission(&mut self, out: Vec<MissionOutput>) {
        for output in out {
            match output {
                MissionOutput::Send(dest, message) => self.gcs.push(dest, message),
                MissionOutput::Status(severity, text) => self.status(severity, &text),
                MissionOutput::Commit(mission) => {
                    self.run.replace(mission);
                    self.save_mission();
                    self.record_waypoints();
                    if self.run.state == RunState::NoMission
                        && self.commander.mode == FlightMode::Mission
                    {
                        self.commander.mode = FlightMode::Hold;
                    }
                    self.push_mission_current();
                }
                MissionOutput::Cleared => {
                    self.run.replace(Mission::default());
                    self.save_mission();
                    self.push_mission_current();
                }
                MissionOutput::SetCurrent(seq) => {
                    self.set_current(seq);
                }
            }
        }
    }

    pub fn set_current(&mut self, seq: u16) -> bool {
        let ok = self.run.set_current(usize::from(seq));
        self.record_waypoints();
        if ok {
            self.status(
                MavSeverity::MAV_SEVERITY_INFO,
                &format!("Current mission item set to {seq}"),
            );
        } else {
            let len = self.run.mission.len();
            self.status(
                MavSeverity::MAV_SEVERITY_ERROR,
                &format!("Set current {seq} refused: mission has {len} items"),
            );
        }
        self.push_mission_current();
        ok
    }

    pub(super) fn ack_command(
        &mut self,
        link: usize,
        peer: Peer,
        command: MavCmd,
        result: MavResult,
    ) {
        self.gcs.push(
            Dest::Link(link),
            MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command,
                result,
                progress: 0,
                result_param2: 0,
                target_system: peer.system_id,
                target_component: peer.component_id,
            }),
        );
    }

    /// DO_REPOSITION: without a position (NaN, as QGroundControl's Pause), hold here; with
    /// one on the plane and inside the geofence, fly there and hold (AUTO.LOITER).
    fn reposition(&mut self, position: Position) -> MavResult {
        match position.to_sim(&self.config.home) {
            None => self.go_to(None, FlightMode::Hold),
            Some(Ok(point)) if self.config.geofence.contains(point.x_m, point.y_m) => {
                self.status(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("Going to {:.2} m north, {:.2} m up", point.x_m, point.y_m),
                );
                self.go_to(Some(point), FlightMode::Hold)
            }
            Some(Ok(point)) => {
                self.status(
                    MavSeverity::MAV_SEVERITY_ERROR,
                    &format!(
                        "Reposition refused: {:.2} m north, {:.2} m up is outside the geofence",
                        point.x_m, point.y_m
                    ),
                );
                MavResult::MAV_RESULT_DENIED
            }
            Some(Err(reason)) => {
                self.status(
                    MavSeverity::MAV_SEVERITY_ERROR,
                    &format!("Reposition refused: {reason}"),
                );
                MavResult::MAV_RESULT_DENIED
            }
        }
    }

    /// NAV_TAKEOFF: the vehicle is already in the air, so climb (or descend) on the spot to the
    /// command's altitude (param7 / z, AMSL for COMMAND_LONG and the global frames) or, without
    /// one, MIS_TAKEOFF_ALT above home, and hold there. Refused outside the world.
    fn takeoff(&mut self, position: Position) -> MavResult {
        let home = self.config.home;
        let up_m = match position {
            Position::Long {
                altitude_amsl_m, ..
            } if altitude_amsl_m.is_finite() => f64::from(altitude_amsl_m) - home.altitude_amsl_m,
            Position::Int { frame, z, .. } if z.is_finite() => match frame {
                MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => {
                    f64::from(z) - home.altitude_amsl_m
                }
                MavFrame::MAV_FRAME_LOCAL_NED => -f64::from(z),
                _ => f64::from(z),
            },
            _ => self.config.mission.takeoff_altitude_m,
        };
        let point = Target::new(self.state.x_m, up_m);
        if !self.config.geofence.contains(point.x_m, point.y_m) {
            self.status(
                MavSeverity::MAV_SEVERITY_ERROR,
                &format!("Takeoff refused: {up_m:.2} m up is outside the geofence"),
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        self.status(
            MavSeverity::MAV_SEVERITY_INFO,
            &format!("Takeoff: to {up_m:.2} m up, then holding"),
        );
        self.go_to(Some(point), FlightMode::Hold)
    }

    /// Runs a command from link `link`; `p` are param1..param7 (COMMAND_INT's x and y as f32),
    /// `position` the command's position fields as sent.
    pub(super) fn on_command(
        &mut self,
        link: usize,
        command: MavCmd,
        p: [f32; 7],
        position: Position,
        now: Instant,
    ) -> MavResult {
        match command {
            MavCmd::MAV_CMD_MISSION_START => {
                let first = (p[0].is_finite() && p[0] >= 0.0)
                    .then_some(p[0] as usize)
                    .filter(|&f| f > 0);
                self.start_mission(first)
            }
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode(ModeRequest::from_params(p[1], p[2])),
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => self.set_mode(ModeRequest::Return),
            MavCmd::MAV_CMD_DO_REPOSITION => self.reposition(position),
            MavCmd::MAV_CMD_NAV_TAKEOFF => self.takeoff(position),
            MavCmd::MAV_CMD_NAV_LAND => {
                self.status(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "Land refused: there is no ground to land on in this world",
                );
                MavResult::MAV_RESULT_DENIED
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let (result, announce) = self.commander.arm_disarm(p[0], p[1]);
                if let Some((severity, text)) = announce {
                    self.status(severity, text);
                }
                result
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = if p[0].is_finite() {
                    p[0] as u32
                } else {
                    u32::MAX
                };
                match self.snapshot().message(id) {
                    Some(message) => {
                        self.gcs.push(Dest::Link(link), message);
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    None => MavResult::MAV_RESULT_UNSUPPORTED,
                }
            }
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => {
                let ok = p[0].is_finite() && p[0] >= 0.0 && self.set_current(p[0] as u16);
                if ok {
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.gcs
                    .push(Dest::Link(link), telemetry::autopilot_version());
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                let message = self.snapshot().message(ids::HOME_POSITION);
                if let Some(message) = message {
                    self.gcs.push(Dest::Link(link), message);
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => self.streams.set_interval(p[0], p[1], now),
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }
}

#[cfg(test)]
mod tests {
    use mavlink::dialects::common::{
        COMMAND_INT_DATA, COMMAND_LONG_DATA, MavModeFlag, SET_MODE_DATA,
    };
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
}
