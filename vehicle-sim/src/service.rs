//! The simulator as a MAVLink peer on UDP: it owns the vehicle state and steps the model.
//!
//! - Lockstep: one step per `HIL_ACTUATOR_CONTROLS` whose `time_usec` is the current sim
//!   time; a command for an earlier time (a retransmit) is answered by re-sending the current
//!   state, so a lost datagram costs a retry, never a skipped or doubled step. Any other
//!   message (a heartbeat) also gets the current state: that is how a flight begins.
//! - Paced lockstep (`lockstep_speed` > 0, PX4's PX4_SIM_SPEED_FACTOR): the same steps, but a
//!   new state is sent no sooner than `dt_secs / speed` after the last, so a flight runs at
//!   `speed` times real time and stays deterministic.
//! - Real time: a step every `dt_secs / speed` of wall time with the last command held.
//!   When the process is starved the sim falls behind the wall clock (as Gazebo's real-time
//!   factor drops) rather than bursting the missed steps open loop: a 25 ms stall at 20x
//!   would otherwise fly 50 steps on one stale command, enough to tumble the drone.
//!
//! With disturbances (`sim.disturbances`, calm by default) the sim steps them as every
//! offline flight does ([`Disturbance`]), sends what the sensors report as the state, and the
//! ground truth beside it (the true state, the motors, the wind; `sitl_link::GroundTruth`).
//!
//! The peer is whoever spoke last (udpin semantics).

use std::future::Future;
use std::net::SocketAddr;
use std::time::Duration;

use mavlink::dialects::common::{HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType};
use sitl_link::{DecodeStats, MavMessage, Sender};
use tokio::net::UdpSocket;
use tokio::time::{Instant, MissedTickBehavior, interval, interval_at, sleep_until};

use crate::disturbance::Disturbance;
use crate::{SimConfig, State, Thrusts, step};

/// How the simulator advances time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// One step per actuator message for the current step.
    Lockstep,
    /// Wall-clock stepping at `speed` times real time.
    Realtime { speed: f64 },
}

/// Everything the service needs besides its socket.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    pub sim: SimConfig,
    pub mode: Mode,
    /// Lockstep pace, times real time: a state is never sent before `dt_secs / speed` of wall
    /// time has passed since the last (PX4's PX4_SIM_SPEED_FACTOR). 0: as fast as the link
    /// answers. Still deterministic: pacing delays states, it never changes a step. Default 0
    /// here; the binary's `--speed` defaults to 1.
    pub lockstep_speed: f64,
    /// MAVLink system id the sim speaks as. Default 1 (the vehicle it simulates).
    pub system_id: u8,
    /// MAVLink component id. Default 25 (MAV_COMP_ID_USER1: not the autopilot's 1).
    pub component_id: u8,
}

impl ServiceConfig {
    pub fn new(sim: SimConfig, mode: Mode) -> Self {
        Self {
            sim,
            mode,
            lockstep_speed: 0.0,
            system_id: 1,
            component_id: 25,
        }
    }
}

/// What a run of the service did, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ServiceReport {
    pub steps: u64,
    pub final_state: State,
    /// Commands outside [0, 1] or NaN, clamped before use.
    pub clamped_commands: u64,
    /// Actuator messages for an earlier step, answered with the current state.
    pub stale_commands: u64,
    /// Actuator messages for a future step, ignored.
    pub future_commands: u64,
    /// Real time: the most steps flown between a state and the command answering it.
    pub max_command_lag_steps: u64,
    /// Real time: steps taken more than one period late (the sim slipped behind the wall
    /// clock by that much).
    pub late_steps: u64,
    pub decode: DecodeStats,
    pub datagrams_in: u64,
    pub send_errors: u64,
}

/// Why a received datagram asks for the state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Publish {
    No,
    /// A heartbeat or a stale command: the current state again.
    Resend,
    /// A step was taken: the new state (paced in lockstep).
    Stepped,
}

/// Sim time of step `index`, µs: exact integer arithmetic so both ends agree.
pub fn time_usec(index: u64, dt_secs: f64) -> u64 {
    (index as f64 * dt_secs * 1e6).round() as u64
}

struct Sim {
    config: ServiceConfig,
    state: State,
    index: u64,
    held: Thrusts,
    peer: Option<SocketAddr>,
    sender: Sender,
    report: ServiceReport,
    /// `None` when calm.
    disturbance: Option<Disturbance>,
}

impl Sim {
    fn new(config: ServiceConfig) -> Self {
        let sim = &config.sim;
        Self {
            disturbance: (!sim.disturbances.is_calm())
                .then(|| Disturbance::new(&sim.disturbances, &sim.model, State::START)),
            sender: Sender::new(config.system_id, config.component_id, None),
            config,
            state: State::START,
            index: 0,
            held: Thrusts::HALF,
            peer: None,
            report: ServiceReport::default(),
        }
    }

    fn now_usec(&self) -> u64 {
        time_usec(self.index, self.config.sim.model.dt_secs)
    }

    fn advance(&mut self, thrusts: Thrusts) {
        let (clamped, changed) = thrusts.clamped();
        if changed {
            self.report.clamped_commands += 1;
        }
        self.state = match &mut self.disturbance {
            None => step(&self.config.sim.model, &self.state, clamped),
            Some(disturbance) => disturbance.step(clamped),
        };
        self.index += 1;
    }

    /// Real time: one step on the wall clock's schedule with the last command held (the
    /// initial half thrust until a command arrives; the last one for good if the link is
    /// lost). `late`: the schedule slipped by more than a period.
    fn realtime_step(&mut self, late: bool) {
        if late {
            self.report.late_steps += 1;
        }
        let held = self.held;
        self.advance(held);
    }

    async fn send(&mut self, socket: &UdpSocket, message: &MavMessage) {
        let Some(peer) = self.peer else { return };
        // The sim link is local and unsigned: no clock needed.
        let bytes = self.sender.encode(message, 0.0);
        if let Err(error) = socket.send_to(&bytes, peer).await {
            self.report.send_errors += 1;
            tracing::debug!(%peer, %error, "send failed");
        }
    }

    async fn publish(&mut self, socket: &UdpSocket) {
        let message = match &self.disturbance {
            None => sitl_link::state_message(self.now_usec(), self.index, &self.state.to_array()),
            Some(disturbance) => {
                let truth = disturbance.truth();
                let ground_truth = sitl_link::GroundTruth {
                    state: truth.state.to_array(),
                    motors: truth.motors,
                    wind_mps: disturbance.wind_mps(),
                    step_index: self.index,
                };
                sitl_link::state_message_with_truth(
                    self.now_usec(),
                    self.index,
                    &disturbance.sensed().to_array(),
                    Some(&ground_truth),
                )
            }
        };
        self.send(socket, &message).await;
    }

    async fn heartbeat(&mut self, socket: &UdpSocket) {
        let message = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GENERIC,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::MAV_MODE_FLAG_HIL_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        self.send(socket, &message).await;
    }

    /// Handles one datagram; returns whether (and why) the state should be published.
    fn receive(&mut self, bytes: &[u8], from: SocketAddr) -> Publish {
        self.report.datagrams_in += 1;
        let frames = sitl_link::decode_datagram(bytes, &mut self.report.decode);
        if frames.is_empty() {
            return Publish::No;
        }
        self.peer = Some(from);
        let mut publish = Publish::No;
        for frame in frames {
            let Some((time, [left, right])) = sitl_link::parse_actuators(&frame.message) else {
                // Anything else (a heartbeat) asks where we are: the start of a flight.
                if self.config.mode == Mode::Lockstep {
                    publish = publish.max(Publish::Resend);
                }
                continue;
            };
            let thrusts = Thrusts::new(left, right);
            match self.config.mode {
                Mode::Realtime { .. } => {
                    self.held = thrusts;
                    let dt_usec = self.config.sim.model.dt_secs * 1e6;
                    let answered = (time as f64 / dt_usec).round() as u64;
                    let lag = self.index.saturating_sub(answered);
                    self.report.max_command_lag_steps = self.report.max_command_lag_steps.max(lag);
                }
                Mode::Lockstep => {
                    let now = self.now_usec();
                    if time == now {
                        self.advance(thrusts);
                        publish = Publish::Stepped;
                    } else if time < now {
                        self.report.stale_commands += 1;
                        publish = publish.max(Publish::Resend);
                    } else {
                        self.report.future_commands += 1;
                    }
                }
            }
        }
        publish
    }
}

/// Runs the simulator on `socket` until `shutdown` resolves. Never panics on input: bad
/// datagrams are counted in the report.
pub async fn run(
    socket: UdpSocket,
    config: ServiceConfig,
    shutdown: impl Future<Output = ()>,
) -> ServiceReport {
    let dt_secs = config.sim.model.dt_secs;
    let mode = config.mode;
    let mut sim = Sim::new(config);
    let mut heartbeat = interval(Duration::from_secs(1));
    heartbeat.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let step_period = match mode {
        Mode::Realtime { speed } => Duration::from_secs_f64(dt_secs / speed),
        // Unused in lockstep; a long period keeps the select arm idle.
        Mode::Lockstep => Duration::from_secs(3600),
    };
    let mut stepper = interval_at(Instant::now() + step_period, step_period);
    // Late steps push the schedule back instead of bursting open loop (see the module doc).
    stepper.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut log_tick = interval(Duration::from_secs(10));
    let speed = sim.config.lockstep_speed;
    let pace =
        (mode == Mode::Lockstep && speed > 0.0).then(|| Duration::from_secs_f64(dt_secs / speed));
    // When the next paced state goes out, and when the last one did.
    let mut paced_at: Option<Instant> = None;
    let mut last_paced: Option<Instant> = None;
    let mut buffer = vec![0u8; 2048];
    tokio::pin!(shutdown);
    tracing::info!(?mode, local = ?socket.local_addr().ok(), "vehicle-sim running");
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            received = socket.recv_from(&mut buffer) => match received {
                Ok((len, from)) => match (sim.receive(&buffer[..len], from), pace) {
                    (Publish::No, _) => {}
                    (Publish::Stepped, Some(period)) => {
                        // Paced lockstep: the new state waits for its wall-clock slot; a late
                        // one goes at once (the pace never bursts to catch up).
                        let now = Instant::now();
                        paced_at = Some(last_paced.map_or(now, |last| (last + period).max(now)));
                    }
                    // A resend while a paced state is pending: that state is the answer.
                    (Publish::Resend, Some(_)) if paced_at.is_some() => {}
                    _ => sim.publish(&socket).await,
                },
                // ICMP port-unreachable from a vanished peer surfaces here on Linux.
                Err(error) => tracing::debug!(%error, "receive failed"),
            },
            scheduled = stepper.tick(), if matches!(mode, Mode::Realtime { .. }) => {
                sim.realtime_step(scheduled.elapsed() > step_period);
                sim.publish(&socket).await;
            }
            () = sleep_until(paced_at.unwrap_or_else(Instant::now)), if paced_at.is_some() => {
                last_paced = paced_at.take();
                sim.publish(&socket).await;
            }
            _ = heartbeat.tick() => sim.heartbeat(&socket).await,
            _ = log_tick.tick() => {
                let r = &sim.report;
                tracing::info!(
                    steps = sim.index,
                    sim_secs = sim.index as f64 * dt_secs,
                    bad_frames = r.decode.errors(),
                    clamped = r.clamped_commands,
                    late_steps = r.late_steps,
                    max_command_lag_steps = r.max_command_lag_steps,
                    "progress"
                );
            }
        }
    }
    sim.report.steps = sim.index;
    sim.report.final_state = sim.state;
    tracing::info!(report = ?sim.report, "vehicle-sim stopped");
    sim.report
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn peer() -> SocketAddr {
        "127.0.0.1:9".parse().expect("an address")
    }

    fn datagram(message: &MavMessage) -> Vec<u8> {
        let header = mavlink::MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        sitl_link::encode(mavlink::MavlinkVersion::V2, header, message)
    }

    fn command(time_usec: u64, left: f64, right: f64) -> Vec<u8> {
        datagram(&sitl_link::actuator_message(time_usec, [left, right]))
    }

    #[test]
    fn real_time_steps_on_the_clock_with_the_last_command_held() {
        let config = ServiceConfig::new(SimConfig::default(), Mode::Realtime { speed: 1.0 });
        let model = config.sim.model;
        let mut sim = Sim::new(config);
        // Before any command: half thrust (hover), the seed's start.
        sim.realtime_step(false);
        let mut expected = step(&model, &State::START, Thrusts::HALF);
        assert_eq!(sim.state, expected);
        // Commands and heartbeats never step in real time, nor ask for a state. (Thrusts that
        // are exact in f32, as the link carries them.)
        let heartbeat = datagram(&MavMessage::HEARTBEAT(Default::default()));
        assert_eq!(sim.receive(&heartbeat, peer()), Publish::No);
        assert_eq!(sim.receive(&command(0, 0.75, 0.625), peer()), Publish::No);
        assert_eq!((sim.index, sim.state), (1, expected));
        assert_eq!(
            sim.report.max_command_lag_steps, 1,
            "answered state 0 at step 1"
        );
        // Then the link is lost: every later step flies the last command.
        for _ in 0..50 {
            sim.realtime_step(false);
            expected = step(&model, &expected, Thrusts::new(0.75, 0.625));
        }
        assert_eq!((sim.index, sim.state), (51, expected));
        assert_eq!(sim.report.late_steps, 0);
        sim.realtime_step(true);
        assert_eq!(sim.report.late_steps, 1, "a late step is counted");
        // A bad command is clamped when flown, and counted once per step.
        sim.receive(&command(52 * 10_000, f64::NAN, 3.0), peer());
        sim.realtime_step(false);
        expected = step(
            &model,
            &step(&model, &expected, Thrusts::new(0.75, 0.625)),
            Thrusts::new(0.0, 1.0),
        );
        assert_eq!(sim.state, expected);
        assert_eq!(sim.report.clamped_commands, 1);
    }

    #[test]
    fn lockstep_steps_once_per_command_for_now_and_resends_otherwise() {
        let config = ServiceConfig::new(SimConfig::default(), Mode::Lockstep);
        let model = config.sim.model;
        let mut sim = Sim::new(config);
        let heartbeat = datagram(&MavMessage::HEARTBEAT(Default::default()));
        assert_eq!(sim.receive(&heartbeat, peer()), Publish::Resend);
        assert_eq!(sim.peer, Some(peer()));
        assert_eq!(
            sim.receive(&command(0, 0.625, 0.625), peer()),
            Publish::Stepped
        );
        assert_eq!(
            sim.state,
            step(&model, &State::START, Thrusts::new(0.625, 0.625))
        );
        assert_eq!(sim.now_usec(), 10_000);
        assert_eq!(
            sim.receive(&command(0, 0.625, 0.625), peer()),
            Publish::Resend
        );
        assert_eq!(sim.report.stale_commands, 1);
        assert_eq!(
            sim.receive(&command(20_000, 0.625, 0.625), peer()),
            Publish::No
        );
        assert_eq!(sim.report.future_commands, 1);
        assert_eq!(sim.index, 1);
        assert_eq!(sim.receive(&[0xFF; 40], peer()), Publish::No, "garbage");
        assert_eq!(sim.report.datagrams_in, 5);
        assert_eq!(time_usec(3, 0.01), 30_000);
    }

    proptest! {
        /// Any datagrams, and actuator messages with any time and any floats: the sim never
        /// panics, steps only on a command for its current time, and its state stays finite.
        #[test]
        fn any_input_steps_only_on_time_and_stays_finite(
            inputs in proptest::collection::vec(
                (any::<bool>(), proptest::collection::vec(any::<u8>(), 0..64), 0u64..4, any::<f32>(), any::<f32>()),
                0..100,
            ),
        ) {
            let mut sim = Sim::new(ServiceConfig::new(SimConfig::default(), Mode::Lockstep));
            for (garbage, bytes, offset, left, right) in inputs {
                let before = sim.index;
                if garbage {
                    sim.receive(&bytes, peer());
                    prop_assert_eq!(sim.index, before);
                    continue;
                }
                // offset 0: a command for now; 1..: stale or future.
                let now = sim.now_usec();
                let time = match offset {
                    0 => now,
                    1 => now.saturating_sub(10_000),
                    _ => now + offset * 10_000,
                };
                let mut controls = [0.0f32; 16];
                controls[0] = left;
                controls[1] = right;
                let message = MavMessage::HIL_ACTUATOR_CONTROLS(mavlink::dialects::common::HIL_ACTUATOR_CONTROLS_DATA {
                    time_usec: time,
                    controls,
                    ..Default::default()
                });
                let header = mavlink::MavHeader { system_id: 1, component_id: 1, sequence: 0 };
                sim.receive(&sitl_link::encode(mavlink::MavlinkVersion::V2, header, &message), peer());
                let stepped = time == now;
                prop_assert_eq!(sim.index, before + u64::from(stepped));
                prop_assert!(sim.state.is_finite(), "{:?}", sim.state);
            }
        }
    }
}
