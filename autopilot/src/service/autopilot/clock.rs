//! What the wall clock and the link watchdogs do to the autopilot: streams due, the policy
//! file, failsafes (and what a GCS-lost hold does), upload retries, the sim link's retry.

use std::time::Instant;

use mavlink::dialects::common::MavSeverity;
use sitl_link::MavMessage;

use super::Autopilot;
use crate::service::commander::{FailsafeEvent, FlightMode};
use crate::service::config::GcsLostAction;
use crate::service::gcs::Dest;
use crate::service::policy_watch::PolicyChange;

impl Autopilot {
    pub(super) fn announce(&mut self, event: FailsafeEvent) {
        if event == FailsafeEvent::GcsLost(GcsLostAction::Hold) {
            self.hold(FlightMode::Hold);
        }
        let (severity, text) = event.announcement();
        self.status(severity, text);
        if event == FailsafeEvent::GcsLost(GcsLostAction::Hold) {
            self.push_mission_current();
        }
    }

    /// Everything due on the wall clock: streams, the policy file, failsafes, the bad-frame
    /// log line, upload retries.
    pub fn tick(&mut self, now: Instant) {
        for id in self.streams.due(now) {
            if let Some(message) = self.snapshot().message(id) {
                self.gcs.push(Dest::All, message);
            }
            // With the status streams: the estimator's wind, when it runs.
            if id == crate::service::telemetry::ids::SYS_STATUS
                && let Some(message) = self.wind_cov()
            {
                self.gcs.push(Dest::All, message);
            }
        }
        self.poll_policy(now);
        for event in self.commander.check(now, &self.config.failsafe) {
            self.announce(event);
        }
        self.gcs.log_bad_frames(self.sim_decode, now);
        let out = self.mission_link.on_tick(self.now_ms(now));
        self.apply_mission(out);
    }

    /// What to send the sim when it has been quiet for the retry interval (lockstep recovery:
    /// the state or the answer was lost): the last command again, or a HEARTBEAT before the
    /// first.
    pub fn sim_retry(&mut self) -> MavMessage {
        match self.last_actuator {
            Some((time_usec, thrusts)) => {
                self.report.actuator_retries += 1;
                sitl_link::actuator_message(time_usec, [thrusts.left, thrusts.right])
            }
            None => self.snapshot().heartbeat(),
        }
    }

    fn poll_policy(&mut self, now: Instant) {
        let Some(watch) = self.watch.as_mut() else {
            return;
        };
        let Some(change) = watch.poll(now) else {
            return;
        };
        let name = watch.file_name();
        match change {
            PolicyChange::Gone => {
                let text = format!(
                    "Policy file {name} is gone; still flying {}",
                    self.policy.name()
                );
                self.status(MavSeverity::MAV_SEVERITY_WARNING, &text);
            }
            PolicyChange::Loaded(policy) => {
                self.policy = policy;
                self.report.policy_swaps += 1;
                let text = format!("Policy now {} from {name}", self.policy.name());
                let time_secs = self.time_secs();
                self.recorder.policy(time_secs, &text);
                self.status(MavSeverity::MAV_SEVERITY_NOTICE, &text);
            }
            PolicyChange::Refused(reason) => {
                self.report.policy_refusals += 1;
                let text = format!(
                    "Policy file {name} refused, still flying {}: {reason}",
                    self.policy.name()
                );
                self.status(MavSeverity::MAV_SEVERITY_ERROR, &text);
            }
        }
    }
}
