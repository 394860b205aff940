//! What the wall clock and the sim link's watchdogs do to the autopilot: streams due, the
//! policy file, failsafes (and what a GCS-lost hold does), upload retries, and keeping the
//! state directory current.

use std::time::Instant;

use mavlink::dialects::common::MavSeverity;

use super::autopilot::Autopilot;
use super::commander::{FailsafeEvent, FlightMode};
use super::config::GcsLostAction;
use super::gcs::Dest;
use super::policy_watch::PolicyChange;

impl Autopilot {
    /// Keeps the mission (after a commit or a clear) in the state directory, if there is one.
    pub(super) fn save_mission(&mut self) {
        let result = self
            .state_dir
            .as_ref()
            .map(|dir| dir.save_mission(&self.run.mission));
        if let Some(Err(error)) = result {
            self.status(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Mission not saved to the state directory: {error}"),
            );
        }
    }

    /// Keeps the parameters (after a PARAM_SET) in the state directory, if there is one.
    pub(super) fn save_params(&mut self) {
        let result = self
            .state_dir
            .as_ref()
            .map(|dir| dir.save_params(&self.config));
        if let Some(Err(error)) = result {
            self.status(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Parameters not saved to the state directory: {error}"),
            );
        }
    }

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

    // --- the clock -------------------------------------------------------------------------

    /// Everything due on the wall clock: streams, the policy file, failsafes, the bad-frame
    /// log line, upload retries.
    pub fn tick(&mut self, now: Instant) {
        for id in self.streams.due(now) {
            if let Some(message) = self.snapshot().message(id) {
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
