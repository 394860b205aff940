//! Commands (COMMAND_LONG / COMMAND_INT): each is answered with a COMMAND_ACK; what has no
//! meaning here is UNSUPPORTED or DENIED with the reason. Modes, RTL, reposition and takeoff
//! are commands too.

#![allow(
    deprecated,
    reason = "clients still send REQUEST_AUTOPILOT_CAPABILITIES, GET_HOME_POSITION and frame 6"
)]

use std::time::Instant;

use mavlink::dialects::common::{COMMAND_ACK_DATA, MavCmd, MavFrame, MavResult, MavSeverity};
use sitl_link::MavMessage;
use sitl_link::frames::{Home, NedVector, int, sim_from_ned};
use vehicle_sim::Target;

use super::Autopilot;
use crate::mission::{PLANE_TOLERANCE_M, Peer};
use crate::service::commander::{FlightMode, ModeRequest};
use crate::service::gcs::Dest;
use crate::service::telemetry::{self, ids};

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
mod tests;
