//! COMMAND_LONG / COMMAND_INT: each command is answered with a COMMAND_ACK; what has no
//! meaning here is UNSUPPORTED.

#![allow(
    deprecated,
    reason = "clients still send REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION"
)]

use std::time::Instant;

use mavlink::dialects::common::{COMMAND_ACK_DATA, MavCmd, MavResult, MavSeverity};
use sitl_link::MavMessage;

use super::autopilot::Autopilot;
use super::commander::ModeRequest;
use super::gcs::Dest;
use super::telemetry::{self, ids};
use crate::mission::Peer;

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

    /// Runs a command from link `link`; `p` are param1..param7 (COMMAND_INT's x and y as f32).
    pub(super) fn on_command(
        &mut self,
        link: usize,
        command: MavCmd,
        p: [f32; 7],
        now: Instant,
    ) -> MavResult {
        match command {
            MavCmd::MAV_CMD_MISSION_START => {
                let first = (p[0].is_finite() && p[0] >= 0.0)
                    .then_some(p[0] as usize)
                    .filter(|&f| f > 0);
                self.start_mission(first)
            }
            MavCmd::MAV_CMD_DO_SET_MODE => match ModeRequest::from_params(p[1], p[2]) {
                ModeRequest::Mission => self.start_mission(None),
                ModeRequest::Hold(mode) => self.hold(mode),
                ModeRequest::Unsupported { main, sub } => {
                    self.status(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!(
                            "Mode {main}.{sub} not supported (AUTO.MISSION, AUTO.LOITER, POSCTL are)"
                        ),
                    );
                    MavResult::MAV_RESULT_UNSUPPORTED
                }
            },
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
