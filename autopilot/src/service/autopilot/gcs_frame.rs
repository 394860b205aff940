//! What a GCS frame does: a HEARTBEAT feeds the GCS-lost failsafe, commands go to
//! `command_handlers` (answered with a COMMAND_ACK), SET_MODE changes the mode, the parameter
//! protocol reads and writes the config, and the MISSION_* protocol goes to the mission link.

#![allow(deprecated, reason = "QGroundControl still sends SET_MODE")]

use std::net::SocketAddr;
use std::time::Instant;

use mavlink::Message;
use mavlink::dialects::common::{PARAM_REQUEST_READ_DATA, PARAM_SET_DATA};
use sitl_link::{Frame, MavMessage};

use super::Autopilot;
use super::command_handlers::Position;
use crate::mission::Peer;
use crate::service::COMPONENT_ID;
use crate::service::commander::ModeRequest;
use crate::service::gcs::Dest;
use crate::service::params;

impl Autopilot {
    /// A datagram from GCS link `link`: every frame in it that passes signing.
    pub fn on_gcs_datagram(&mut self, link: usize, bytes: &[u8], from: SocketAddr, now: Instant) {
        for frame in self.gcs.receive(link, bytes, from, now) {
            self.on_gcs_frame(link, frame, now);
        }
    }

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
            MavMessage::PARAM_REQUEST_LIST(_) => self.param_list(link),
            MavMessage::PARAM_REQUEST_READ(r) => self.param_read(link, r),
            MavMessage::PARAM_SET(p) => self.param_set(p),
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

    /// PARAM_REQUEST_LIST: every parameter, in index order, to the link that asked.
    fn param_list(&mut self, link: usize) {
        for index in 0..params::PARAMS.len() {
            let value = params::value_message(&self.config, index);
            self.gcs.push(Dest::Link(link), value);
        }
    }

    /// PARAM_REQUEST_READ: by index, or by name when the index is -1; an unknown one gets no
    /// answer.
    fn param_read(&mut self, link: usize, request: &PARAM_REQUEST_READ_DATA) {
        let index = match usize::try_from(request.param_index) {
            Ok(index) => Some(index).filter(|&i| i < params::PARAMS.len()),
            Err(_) => request.param_id.to_str().ok().and_then(params::find),
        };
        if let Some(index) = index {
            let value = params::value_message(&self.config, index);
            self.gcs.push(Dest::Link(link), value);
        }
    }

    /// PARAM_SET: the config field written (and kept) or the refusal announced; every link
    /// hears the value now, as PX4's do, changed or not.
    fn param_set(&mut self, set: &PARAM_SET_DATA) {
        let name = set.param_id.to_str().unwrap_or("").to_owned();
        let outcome = params::set(&mut self.config, &name, set.param_value, set.param_type);
        match outcome.refusal {
            Some((severity, text)) => self.status(severity, &text),
            None => self.save_params(),
        }
        if let Some(answer) = outcome.answer {
            self.gcs.push(Dest::All, answer);
        }
    }
}
