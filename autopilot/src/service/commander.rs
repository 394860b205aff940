//! The commander (as PX4's): flight mode, arming, and the two failsafes, GCS lost and sim lost.
//! Sans-IO: every call takes `now`; what it decides comes back as values for the service to
//! announce.

use std::time::{Duration, Instant};

use mavlink::dialects::common::{MavResult, MavSeverity};

use super::config::{Failsafe, GcsLostAction};

/// PX4's main modes and AUTO sub-modes (custom_mode = main << 16 | sub << 24).
pub mod px4 {
    pub const MAIN_POSCTL: u8 = 3;
    pub const MAIN_AUTO: u8 = 4;
    pub const SUB_AUTO_TAKEOFF: u8 = 2;
    pub const SUB_AUTO_LOITER: u8 = 3;
    pub const SUB_AUTO_MISSION: u8 = 4;
    pub const SUB_AUTO_RTL: u8 = 5;
    pub const SUB_AUTO_LAND: u8 = 6;

    pub const fn custom_mode(main: u8, sub: u8) -> u32 {
        ((main as u32) << 16) | ((sub as u32) << 24)
    }
}

/// The flight mode, reported in HEARTBEAT in PX4's layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// AUTO.LOITER: hold position (the start mode, and after a mission completes).
    Hold,
    /// AUTO.MISSION: fly the stored mission.
    Mission,
    /// POSCTL: hold position (accepted for clients that switch to it).
    Position,
    /// AUTO.RTL: fly home (the sim origin) and hold there.
    Return,
}

impl FlightMode {
    pub fn custom_mode(self) -> u32 {
        match self {
            FlightMode::Hold => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_AUTO_LOITER),
            FlightMode::Mission => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_AUTO_MISSION),
            FlightMode::Position => px4::custom_mode(px4::MAIN_POSCTL, 0),
            FlightMode::Return => px4::custom_mode(px4::MAIN_AUTO, px4::SUB_AUTO_RTL),
        }
    }

    /// PX4's name of the mode, for messages.
    pub fn name(self) -> &'static str {
        match self {
            FlightMode::Hold => "AUTO.LOITER",
            FlightMode::Mission => "AUTO.MISSION",
            FlightMode::Position => "POSCTL",
            FlightMode::Return => "AUTO.RTL",
        }
    }
}

/// What a mode change (DO_SET_MODE or SET_MODE, as PX4 main and sub mode) asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeRequest {
    /// AUTO.MISSION: start or resume the mission.
    Mission,
    /// AUTO.LOITER or POSCTL: hold where the vehicle is.
    Hold(FlightMode),
    /// AUTO.RTL: fly home and hold there.
    Return,
    /// A mode with no meaning here, and why.
    Refused {
        main: u8,
        sub: u8,
        reason: &'static str,
    },
}

impl ModeRequest {
    /// From PX4's main and sub mode.
    pub fn from_px4(main: u8, sub: u8) -> Self {
        let refused = |reason| ModeRequest::Refused { main, sub, reason };
        match (main, sub) {
            (px4::MAIN_AUTO, px4::SUB_AUTO_MISSION) => ModeRequest::Mission,
            (px4::MAIN_AUTO, px4::SUB_AUTO_LOITER) => ModeRequest::Hold(FlightMode::Hold),
            (px4::MAIN_AUTO, px4::SUB_AUTO_RTL) => ModeRequest::Return,
            (px4::MAIN_POSCTL, _) => ModeRequest::Hold(FlightMode::Position),
            (px4::MAIN_AUTO, px4::SUB_AUTO_LAND) => {
                refused("there is no ground to land on in this world")
            }
            (px4::MAIN_AUTO, px4::SUB_AUTO_TAKEOFF) => refused("the vehicle is already in the air"),
            _ => refused("AUTO.MISSION, AUTO.LOITER, AUTO.RTL and POSCTL are"),
        }
    }

    /// From DO_SET_MODE's param2 (main mode) and param3 (sub mode); NaN reads as 0.
    pub fn from_params(main: f32, sub: f32) -> Self {
        let main = if main.is_finite() { main as u8 } else { 0 };
        let sub = if sub.is_finite() { sub as u8 } else { 0 };
        Self::from_px4(main, sub)
    }

    /// From SET_MODE (message #11, QGroundControl's way): PX4's custom mode, when the base
    /// mode says it is one.
    pub fn from_set_mode(base_mode: u8, custom_mode: u32) -> Self {
        const CUSTOM_MODE_ENABLED: u8 = 1;
        if base_mode & CUSTOM_MODE_ENABLED == 0 {
            return ModeRequest::Refused {
                main: 0,
                sub: 0,
                reason: "only PX4 custom modes are understood (base mode without CUSTOM_MODE_ENABLED)",
            };
        }
        Self::from_px4((custom_mode >> 16) as u8, (custom_mode >> 24) as u8)
    }
}

/// Magic param2 of a forced disarm (MAVLink's convention).
pub const FORCE_DISARM: f32 = 21196.0;

/// A failsafe transition, to be announced (and, for a GCS lost with `hold`, acted on).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailsafeEvent {
    GcsLost(GcsLostAction),
    GcsRegained,
    SimLost,
    SimRestored,
}

impl FailsafeEvent {
    /// The STATUSTEXT announcing it.
    pub fn announcement(self) -> (MavSeverity, &'static str) {
        match self {
            FailsafeEvent::GcsLost(GcsLostAction::Continue) => (
                MavSeverity::MAV_SEVERITY_WARNING,
                "GCS lost: continuing the mission",
            ),
            FailsafeEvent::GcsLost(GcsLostAction::Hold) => (
                MavSeverity::MAV_SEVERITY_WARNING,
                "GCS lost: holding position",
            ),
            FailsafeEvent::GcsRegained => (MavSeverity::MAV_SEVERITY_NOTICE, "GCS regained"),
            FailsafeEvent::SimLost => (
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "Sim link lost: no state for 2 s",
            ),
            FailsafeEvent::SimRestored => (MavSeverity::MAV_SEVERITY_NOTICE, "Sim link restored"),
        }
    }
}

/// Mode, arming and link watchdogs.
#[derive(Debug)]
pub struct Commander {
    mode: FlightMode,
    armed: bool,
    sim_lost_after: Duration,
    /// When a GCS last sent a HEARTBEAT; `None` until the first (the failsafe is not armed).
    last_gcs_heartbeat: Option<Instant>,
    gcs_lost: bool,
    last_sim_state: Instant,
    sim_lost: bool,
}

impl Commander {
    /// As in the seed, the vehicle starts in the air at home, armed, holding position.
    pub fn new(sim_lost_after: Duration, now: Instant) -> Self {
        Self {
            mode: FlightMode::Hold,
            armed: true,
            sim_lost_after,
            last_gcs_heartbeat: None,
            gcs_lost: false,
            last_sim_state: now,
            sim_lost: false,
        }
    }

    /// The flight mode the HEARTBEAT reports.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// Enters `mode` (the autopilot decides when: a mission started, completed or paused, a
    /// hold, a return).
    pub fn set_mode(&mut self, mode: FlightMode) {
        self.mode = mode;
    }

    /// Whether the motors run (only a forced disarm stops them).
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// A GCS HEARTBEAT: arms the GCS-lost failsafe, and ends a loss.
    pub fn on_gcs_heartbeat(&mut self, now: Instant) -> Option<FailsafeEvent> {
        self.last_gcs_heartbeat = Some(now);
        std::mem::take(&mut self.gcs_lost).then_some(FailsafeEvent::GcsRegained)
    }

    /// A state from the sim: ends a sim-link loss.
    pub fn on_sim_state(&mut self, now: Instant) -> Option<FailsafeEvent> {
        self.last_sim_state = now;
        std::mem::take(&mut self.sim_lost).then_some(FailsafeEvent::SimRestored)
    }

    /// The GCS-lost failsafe (armed by the first GCS HEARTBEAT, fired once per loss) with the
    /// `failsafe` settings now (they may change in flight), then the sim-lost one.
    pub fn check(&mut self, now: Instant, failsafe: &Failsafe) -> Vec<FailsafeEvent> {
        let mut events = Vec::new();
        if let Some(last) = self.last_gcs_heartbeat
            && !self.gcs_lost
            && now.duration_since(last).as_secs_f64() >= failsafe.gcs_lost_secs
        {
            self.gcs_lost = true;
            events.push(FailsafeEvent::GcsLost(failsafe.gcs_lost_action));
        }
        if !self.sim_lost && now.duration_since(self.last_sim_state) >= self.sim_lost_after {
            self.sim_lost = true;
            events.push(FailsafeEvent::SimLost);
        }
        events
    }

    /// COMPONENT_ARM_DISARM: arming is accepted (the vehicle flies armed); disarming in the air
    /// only when forced.
    pub fn arm_disarm(
        &mut self,
        arm: f32,
        force: f32,
    ) -> (MavResult, Option<(MavSeverity, &'static str)>) {
        if arm >= 0.5 {
            let announce = (!self.armed).then_some((MavSeverity::MAV_SEVERITY_INFO, "Armed"));
            self.armed = true;
            (MavResult::MAV_RESULT_ACCEPTED, announce)
        } else if force == FORCE_DISARM {
            self.armed = false;
            (
                MavResult::MAV_RESULT_ACCEPTED,
                Some((
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "Disarmed in the air (forced): motors off",
                )),
            )
        } else {
            (
                MavResult::MAV_RESULT_DENIED,
                Some((
                    MavSeverity::MAV_SEVERITY_ERROR,
                    "Disarm refused: in the air (force with 21196)",
                )),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn failsafe(action: GcsLostAction) -> Failsafe {
        Failsafe {
            gcs_lost_secs: 5.0,
            gcs_lost_action: action,
        }
    }

    fn commander(t0: Instant) -> Commander {
        Commander::new(Duration::from_secs(2), t0)
    }

    fn secs(s: f64) -> Duration {
        Duration::from_secs_f64(s)
    }

    #[test]
    fn starts_armed_and_holding() {
        let c = commander(Instant::now());
        assert!(c.armed);
        assert_eq!(c.mode, FlightMode::Hold);
        assert_eq!(c.mode.custom_mode(), 0x0304_0000);
    }

    #[test]
    fn gcs_lost_fires_at_the_configured_time_once_and_only_after_a_heartbeat() {
        let t0 = Instant::now();
        let mut c = commander(t0);
        let hold = failsafe(GcsLostAction::Hold);
        // Never heard a GCS: no GCS failsafe, however long (the sim keeps talking here).
        for s in [0.0, 10.0, 100.0] {
            c.on_sim_state(t0 + secs(s));
            assert!(c.check(t0 + secs(s), &hold).is_empty());
        }
        c.on_gcs_heartbeat(t0 + secs(100.0));
        c.on_sim_state(t0 + secs(104.9));
        assert!(
            c.check(t0 + secs(104.9), &hold).is_empty(),
            "not before 5 s"
        );
        c.on_sim_state(t0 + secs(105.0));
        assert_eq!(
            c.check(t0 + secs(105.0), &hold),
            vec![FailsafeEvent::GcsLost(GcsLostAction::Hold)]
        );
        c.on_sim_state(t0 + secs(106.0));
        assert!(
            c.check(t0 + secs(106.0), &hold).is_empty(),
            "fires once per loss"
        );
        assert_eq!(
            c.on_gcs_heartbeat(t0 + secs(107.0)),
            Some(FailsafeEvent::GcsRegained)
        );
        assert_eq!(c.on_gcs_heartbeat(t0 + secs(107.5)), None);
    }

    #[test]
    fn sim_lost_after_its_silence_and_restored_by_a_state() {
        let t0 = Instant::now();
        let mut c = commander(t0);
        let hold = failsafe(GcsLostAction::Continue);
        assert!(c.check(t0 + secs(1.99), &hold).is_empty());
        assert_eq!(c.check(t0 + secs(2.0), &hold), vec![FailsafeEvent::SimLost]);
        assert!(c.check(t0 + secs(3.0), &hold).is_empty());
        assert_eq!(
            c.on_sim_state(t0 + secs(3.0)),
            Some(FailsafeEvent::SimRestored)
        );
        assert_eq!(c.on_sim_state(t0 + secs(3.01)), None);
    }

    #[test]
    fn disarm_in_the_air_needs_force() {
        let mut c = commander(Instant::now());
        assert_eq!(
            c.arm_disarm(1.0, 0.0),
            (MavResult::MAV_RESULT_ACCEPTED, None)
        );
        let (result, _) = c.arm_disarm(0.0, 0.0);
        assert_eq!(result, MavResult::MAV_RESULT_DENIED);
        assert!(c.armed);
        let (result, _) = c.arm_disarm(0.0, FORCE_DISARM);
        assert_eq!(result, MavResult::MAV_RESULT_ACCEPTED);
        assert!(!c.armed);
        let (result, announce) = c.arm_disarm(1.0, 0.0);
        assert_eq!(result, MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(announce, Some((MavSeverity::MAV_SEVERITY_INFO, "Armed")));
    }

    #[test]
    fn set_mode_requests() {
        assert_eq!(ModeRequest::from_params(4.0, 4.0), ModeRequest::Mission);
        assert_eq!(
            ModeRequest::from_params(4.0, 3.0),
            ModeRequest::Hold(FlightMode::Hold)
        );
        assert_eq!(
            ModeRequest::from_params(3.0, f32::NAN),
            ModeRequest::Hold(FlightMode::Position)
        );
        assert!(matches!(
            ModeRequest::from_params(f32::NAN, 4.0),
            ModeRequest::Refused {
                main: 0,
                sub: 4,
                ..
            }
        ));
        assert_eq!(ModeRequest::from_params(4.0, 5.0), ModeRequest::Return);
        assert!(matches!(
            ModeRequest::from_params(4.0, 6.0),
            ModeRequest::Refused { reason, .. } if reason.contains("no ground")
        ));
        // SET_MODE carries the custom mode as HEARTBEAT does.
        for mode in [FlightMode::Hold, FlightMode::Return, FlightMode::Position] {
            let request = ModeRequest::from_set_mode(1, mode.custom_mode());
            let expected = match mode {
                FlightMode::Return => ModeRequest::Return,
                other => ModeRequest::Hold(other),
            };
            assert_eq!(request, expected, "{}", mode.name());
        }
        assert_eq!(
            ModeRequest::from_set_mode(1, FlightMode::Mission.custom_mode()),
            ModeRequest::Mission
        );
        assert!(matches!(
            ModeRequest::from_set_mode(0, FlightMode::Mission.custom_mode()),
            ModeRequest::Refused { .. }
        ));
    }
}
