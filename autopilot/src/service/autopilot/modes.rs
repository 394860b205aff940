//! Mode changes the autopilot makes: a mission started, paused or held, a return, a go-to, the
//! current item set. The commander holds the mode; these decide it.

use mavlink::dialects::common::{MavResult, MavSeverity};
use vehicle_sim::Target;

use super::Autopilot;
use crate::mission::RunState;
use crate::service::commander::{FlightMode, ModeRequest};

impl Autopilot {
    pub fn start_mission(&mut self, first: Option<usize>) -> MavResult {
        if !self.run.start(first) {
            self.status(
                MavSeverity::MAV_SEVERITY_ERROR,
                "Mission start refused: no mission uploaded",
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        self.commander.set_mode(FlightMode::Mission);
        self.goto = None;
        // A mission flies as `trainer eval` flies a benchmark: the policy starts with no
        // memory of the hold before it (the Q-table decides at once, the network's fed-back
        // outputs start from hover), so when the start was sent does not change the flight.
        self.policy.reset();
        self.log_mission_start = true;
        self.record_waypoints();
        self.push_position();
        self.status(
            MavSeverity::MAV_SEVERITY_INFO,
            &format!(
                "Mission started at item {} of {}",
                self.run.current,
                self.run.mission.len()
            ),
        );
        self.push_mission_current();
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Holds where the vehicle is (a running mission pauses there) in `mode`.
    pub fn hold(&mut self, mode: FlightMode) -> MavResult {
        if self.run.state == RunState::Active {
            self.hold_point = self.here();
            self.run.pause();
        }
        if self.goto.is_some() {
            // Leaving a return or a go-to: stop where the vehicle is.
            self.goto = Some(self.here());
        }
        self.commander.set_mode(mode);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Flies to `point` (or holds where the vehicle is) in `mode`; a running mission pauses.
    pub fn go_to(&mut self, point: Option<Target>, mode: FlightMode) -> MavResult {
        self.hold(mode);
        self.goto = Some(point.unwrap_or_else(|| self.here()));
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// A mode change, from DO_SET_MODE or SET_MODE; the next HEARTBEAT shows it.
    pub fn set_mode(&mut self, request: ModeRequest) -> MavResult {
        match request {
            ModeRequest::Mission => self.start_mission(None),
            ModeRequest::Hold(mode) => self.hold(mode),
            ModeRequest::Return => {
                self.status(MavSeverity::MAV_SEVERITY_INFO, "Returning home (AUTO.RTL)");
                self.go_to(Some(Target::ORIGIN), FlightMode::Return)
            }
            ModeRequest::Refused { main, sub, reason } => {
                self.status(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Mode {main}.{sub} refused: {reason}"),
                );
                MavResult::MAV_RESULT_UNSUPPORTED
            }
        }
    }

    /// MISSION_SET_CURRENT or DO_SET_MISSION_CURRENT: whether `seq` is now the current item.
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
