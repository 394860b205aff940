//! What a GCS frame does: a HEARTBEAT feeds the GCS-lost failsafe, COMMAND_LONG / COMMAND_INT
//! are run and answered with a COMMAND_ACK (what has no meaning here is UNSUPPORTED), and the
//! MISSION_* protocol goes to the mission link, whose outputs are applied here.

#![allow(
    deprecated,
    reason = "clients still send REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION"
)]

use std::time::Instant;

use mavlink::Message;
use mavlink::dialects::common::{COMMAND_ACK_DATA, MavCmd, MavResult, MavSeverity};
use sitl_link::{Frame, MavMessage};

use super::COMPONENT_ID;
use super::autopilot::Autopilot;
use super::commander::{FlightMode, ModeRequest};
use super::gcs::Dest;
use super::mission_link::MissionOutput;
use super::telemetry::{self, ids};
use crate::mission::{Mission, Peer, RunState};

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
                let result = self.on_command(link, c.command, params, now);
                self.ack_command(link, peer, c.command, result);
            }
            MavMessage::COMMAND_INT(c) => {
                let params = [
                    c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                ];
                let result = self.on_command(link, c.command, params, now);
                self.ack_command(link, peer, c.command, result);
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
