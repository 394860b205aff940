//! The mission link's outputs applied to the autopilot: replies queued, a completed upload
//! flown (and kept), a cleared mission forgotten, the current item set.

use mavlink::dialects::common::MavSeverity;
use sitl_link::MavMessage;

use super::Autopilot;
use crate::mission::{Mission, RunState};
use crate::service::commander::FlightMode;
use crate::service::gcs::Dest;
use crate::service::mission_link::MissionHost;

impl MissionHost for Autopilot {
    fn send(&mut self, dest: Dest, message: MavMessage) {
        self.gcs.push(dest, message);
    }

    fn status(&mut self, severity: MavSeverity, text: &str) {
        Autopilot::status(self, severity, text);
    }

    fn commit(&mut self, mission: Mission) {
        self.run.replace(mission);
        self.save_mission();
        self.record_waypoints();
        if self.run.state == RunState::NoMission && self.commander.mode() == FlightMode::Mission {
            self.commander.set_mode(FlightMode::Hold);
        }
        self.push_mission_current();
    }

    fn clear(&mut self) {
        self.run.replace(Mission::default());
        self.save_mission();
        self.push_mission_current();
    }

    fn set_current(&mut self, seq: u16) -> bool {
        Autopilot::set_current(self, seq)
    }
}
