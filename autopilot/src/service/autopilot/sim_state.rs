//! A state from the sim: the mission's progress (hits, completion) always, and for the newest
//! of those queued, the policy's command.

use std::time::Instant;

use mavlink::dialects::common::{MISSION_ITEM_REACHED_DATA, MavSeverity};
use policy::Observation;
use sitl_link::MavMessage;
use vehicle_sim::{State, Target, Thrusts};

use super::Autopilot;
use crate::mission::RunEvent;
use crate::service::commander::FlightMode;
use crate::service::gcs::Dest;
use crate::service::recorder::Level;

/// One state message from the sim: its time, the state (as the sensors report it), and the
/// ground truth when a disturbed sim sends it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimReading {
    pub time_usec: u64,
    pub state: [f64; 6],
    pub truth: Option<sitl_link::GroundTruth>,
}

impl Autopilot {
    /// The states in one datagram from the sim (bad frames counted).
    pub fn decode_states(&mut self, bytes: &[u8]) -> Vec<SimReading> {
        sitl_link::decode_datagram(bytes, &mut self.sim_decode)
            .iter()
            .filter_map(|frame| {
                let (time_usec, state) = sitl_link::parse_state(&frame.message)?;
                Some(SimReading {
                    time_usec,
                    state,
                    truth: sitl_link::parse_ground_truth(&frame.message),
                })
            })
            .collect()
    }

    /// States read together, oldest first: each advances the mission, and only the newest is
    /// answered (after a stall in real time, acting on the newest keeps a backlog from turning
    /// into control latency). A copy right behind its original (the sim re-sends on retries)
    /// is not newer.
    pub fn on_sim_states(
        &mut self,
        mut states: Vec<SimReading>,
        now: Instant,
    ) -> Option<MavMessage> {
        states.dedup_by_key(|reading| reading.time_usec);
        let last = states.len().saturating_sub(1);
        let mut answer = None;
        for (index, reading) in states.into_iter().enumerate() {
            let state = State::from_array(reading.state);
            let time_usec = reading.time_usec;
            self.ground_truth = reading.truth;
            answer = self
                .on_sim_state(time_usec, state, index == last, now)
                .or(answer);
        }
        answer
    }

    /// Takes in a sim state: mission progress always, and with `answer` the policy's command
    /// for it (returned as the actuator message). Unanswered states are ones a newer state
    /// overtook in the socket queue.
    pub fn on_sim_state(
        &mut self,
        time_usec: u64,
        state: State,
        answer: bool,
        now: Instant,
    ) -> Option<MavMessage> {
        if let Some(event) = self.commander.on_sim_state(now) {
            self.announce(event);
        }
        self.report.sim_states += 1;
        if !self.is_new_sim_time(time_usec) {
            return None;
        }
        self.sim_time_usec = Some(time_usec);
        let state = self.estimate(state);
        self.state = state;
        let time_secs = time_usec as f64 / 1e6;
        self.advance_mission(&state, time_secs);
        let target = self.target();
        if !answer {
            self.report.overtaken_states += 1;
            let held = self
                .last_actuator
                .map_or(Thrusts::new(0.0, 0.0), |(_, t)| t);
            self.recorder.step(time_secs, &state, held, target);
            return None;
        }
        let thrusts = if self.commander.armed() {
            self.decide(time_usec, state, target)
        } else {
            Thrusts::new(0.0, 0.0)
        };
        self.last_actuator = Some((time_usec, thrusts));
        self.recorder.step(time_secs, &state, thrusts, target);
        if let Some(truth) = self.ground_truth {
            self.recorder
                .truth(time_secs, &State::from_array(truth.state), truth.wind_mps);
        }
        Some(sitl_link::actuator_message(
            time_usec,
            [thrusts.left, thrusts.right],
        ))
    }

    /// What the autopilot believes the state is: the reading itself, or with noisy sensors
    /// the estimator's state once it has predicted under the last command sent (what the sim
    /// flew since the reading before) and taken this reading in. A policy that plans in the
    /// wind (`Policy::reads_wind`) has the estimator run with perfect sensors too, for the
    /// wind alone, as `trainer eval` runs it; the state stays the reading then.
    fn estimate(&mut self, reading: State) -> State {
        let sensors = &self.config.sensors;
        if sensors.are_perfect() && !self.policy.reads_wind() {
            self.estimator = None;
            return reading;
        }
        let command = self
            .last_actuator
            .map_or(Thrusts::new(0.0, 0.0), |(_, thrusts)| thrusts);
        let estimator = match &mut self.estimator {
            // The first reading starts the filter, as `trainer eval`'s flight starts it.
            None => self
                .estimator
                .insert(vehicle_sim::estimator::Estimator::new(
                    &vehicle_sim::ModelParams::default(),
                    sensors,
                    reading,
                )),
            Some(estimator) => {
                estimator.step(command, reading);
                estimator
            }
        };
        if estimator.filters_state() {
            estimator.state()
        } else {
            reading
        }
    }

    /// WIND_COV from the estimator (NED: north is the sim's x, down its -y), as PX4's EKF2
    /// reports its wind estimate; `None` without an estimator.
    pub(super) fn wind_cov(&self) -> Option<MavMessage> {
        let estimator = self.estimator.as_ref()?;
        let [wind_x, wind_y] = estimator.wind_mps();
        let [var_x, var_y] = estimator.wind_variance();
        Some(MavMessage::WIND_COV(
            mavlink::dialects::common::WIND_COV_DATA {
                time_usec: self.sim_time_usec.unwrap_or(0),
                wind_x: wind_x as f32,
                wind_y: 0.0,
                wind_z: -wind_y as f32,
                var_horiz: var_x as f32,
                var_vert: var_y as f32,
                wind_alt: f32::NAN,
                horiz_accuracy: var_x.sqrt() as f32,
                vert_accuracy: var_y.sqrt() as f32,
            },
        ))
    }

    /// False for a copy of the last state (the sim answers heartbeats and stale commands with
    /// its state): answering copies would double the exchange for good, and lost messages are
    /// recovered by the retry timer instead. Time going back is a restarted sim: announced,
    /// and flown on from there.
    fn is_new_sim_time(&mut self, time_usec: u64) -> bool {
        match self.sim_time_usec {
            Some(known) if time_usec == known => {
                self.report.duplicate_states += 1;
                false
            }
            Some(known) if time_usec < known => {
                // A new flight: the filter starts over at its first reading.
                self.estimator = None;
                self.status(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!(
                        "Sim time went back to {:.2} s (sim restarted?); resyncing",
                        time_usec as f64 / 1e6
                    ),
                );
                true
            }
            _ => true,
        }
    }

    /// The mission's hits and completion at `state`, announced and recorded.
    fn advance_mission(&mut self, state: &State, time_secs: f64) {
        let default_radius_m = self.config.mission.default_acceptance_radius_m;
        let events = self.run.update(state, time_secs, default_radius_m);
        if !events.is_empty() {
            self.record_waypoints();
        }
        for event in events {
            match event {
                RunEvent::Reached(seq) => {
                    self.report.waypoints_reached += 1;
                    self.recorder
                        .event(time_secs, Level::Info, &format!("Reached waypoint {seq}"));
                    self.push_position();
                    self.gcs.push(
                        Dest::All,
                        MavMessage::MISSION_ITEM_REACHED(MISSION_ITEM_REACHED_DATA { seq }),
                    );
                }
                RunEvent::Current(_) => self.push_mission_current(),
                RunEvent::Complete => {
                    self.commander.set_mode(FlightMode::Hold);
                    self.push_mission_current();
                    self.status(
                        MavSeverity::MAV_SEVERITY_INFO,
                        "Mission complete, holding at the last waypoint",
                    );
                }
            }
        }
    }

    /// The policy's command at `state` toward `target` (and the upcoming waypoints).
    fn decide(&mut self, time_usec: u64, state: State, target: Target) -> Thrusts {
        if std::mem::take(&mut self.log_mission_start) {
            // Rust prints an f64 as the shortest text that parses back to it: the offline
            // flight starts from exactly this state.
            let text = |values: &[f64]| values.iter().map(f64::to_string).collect::<Vec<_>>();
            match self.ground_truth {
                None => tracing::info!(
                    "mission flown from sim time {time_usec} us, state: --start-state {}",
                    text(&state.to_array()).join(",")
                ),
                // A disturbed sim: the replay starts from the truth and joins the
                // disturbances where the sim's are.
                Some(truth) => {
                    let estimate = self.estimator.as_ref().map_or(String::new(), |e| {
                        format!(
                            " --start-estimate {}",
                            text(&e.estimate().to_values()).join(",")
                        )
                    });
                    tracing::info!(
                        "mission flown from sim time {time_usec} us, state: --start-state {} \
                         --disturbance-step {} --start-motors {}{estimate}",
                        text(&truth.state).join(","),
                        truth.step_index,
                        text(&truth.motors).join(",")
                    );
                }
            }
        }
        let observation = Observation {
            state,
            target,
            upcoming: self.upcoming(),
            wind_mps: vehicle_sim::estimator::believed_wind(self.estimator.as_ref()),
            position_sigma_m: vehicle_sim::estimator::position_sigma_m(self.estimator.as_ref()),
        };
        let thrusts = self.policy.act(&observation);
        // Off unless asked (RUST_LOG=autopilot::decisions=trace): every decision exactly, to
        // compare with `trainer eval --decisions-csv` line by line.
        tracing::trace!(
            target: "autopilot::decisions",
            "{time_usec},{}",
            observation.decision_text(thrusts)
        );
        thrusts
    }
}
