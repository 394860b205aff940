//! What a GCS frame does: a HEARTBEAT feeds the GCS-lost failsafe, commands go to `commands`
//! (answered with a COMMAND_ACK), SET_MODE changes the mode, the parameter protocol reads and
//! writes the config, and the MISSION_* protocol goes to the mission link, whose outputs are
//! applied here.

#![allow(deprecated, reason = "QGroundControl still sends SET_MODE")]

use std::time::Instant;

use mavlink::Message;
use mavlink::dialects::common::MavSeverity;
use sitl_link::{Frame, MavMessage};

use super::COMPONENT_ID;
use super::autopilot::Autopilot;
use super::commander::{FlightMode, ModeRequest};
use super::commands::Position;
use super::gcs::Dest;
use super::mission_link::MissionOutput;
use super::params;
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
}
