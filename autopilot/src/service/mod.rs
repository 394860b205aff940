//! The autopilot as a MAVLink service: one sim link and any number of GCS links over UDP.
//!
//! Split along PX4's lines, each part sans-IO with the clock passed in:
//! - [`commander`]: flight mode, arming, the GCS-lost and sim-lost failsafes.
//! - [`mission_link`]: the MISSION_* protocol and which link owns an upload.
//! - [`telemetry`]: message builders, named message ids, streams and their intervals.
//! - [`gcs`]: the GCS links: peers, outbox, signing, STATUSTEXT chunking, bad frames.
//! - [`params`]: the parameter protocol over the config (PX4's names where PX4 has them).
//! - [`policy_watch`]: the policy file, re-read when it is replaced.
//! - [`recorder`]: where a flight is recorded (rerun, or nowhere).
//! - [`state`]: the state directory (parameters and the mission, across restarts).
//! - `autopilot`, `gcs_frames`, `commands` and `ticks`: the state they share, and what GCS
//!   frames, commands and the clock do to it.
//!
//! This file is the wiring: one task owns the [`autopilot::Autopilot`] and reacts to a state
//! from the sim (run the mission and the policy, answer with actuators), a datagram from a GCS
//! (through a bounded channel from one reader task per link), and wall-clock ticks.
//!
//! Conventions (README, "MAVLink decisions"): system 1, component 1, MAVLink 2 out, v1 and v2
//! in; target 0 is addressed to us; each GCS link answers the peer it last heard from.

mod autopilot;
pub mod commander;
mod commands;
pub mod config;
pub mod gcs;
mod gcs_frames;
pub mod mission_link;
pub mod params;
pub mod policy_watch;
pub mod recorder;
pub mod state;
pub mod telemetry;
mod ticks;
#[cfg(test)]
#[allow(
    deprecated,
    reason = "clients still send MISSION_SET_CURRENT and frame 6"
)]
mod traffic_tests;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use sitl_link::signing::SigningKey;
use sitl_link::{DecodeStats, Sender};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::time::{Instant, MissedTickBehavior, interval};
use vehicle_sim::State;

use self::autopilot::Autopilot;
pub use self::commander::{FORCE_DISARM, FlightMode, px4};
pub use self::config::{AutopilotConfig, Failsafe, GcsLostAction, LinkTimings};
pub use self::gcs::SigningRefusals;
pub use self::policy_watch::POLICY_POLL;
pub use self::recorder::{NoRecorder, Recorder};
pub use self::state::StateDir;
use policy::Policy;

/// The autopilot's component id: MAVSDK only discovers an autopilot speaking from 1.
pub const COMPONENT_ID: u8 = 1;

/// The sim link: a socket and the simulator's address.
#[derive(Debug)]
pub struct SimLink {
    pub socket: UdpSocket,
    pub address: SocketAddr,
}

/// One GCS link: a socket and, for udpout, where to send before anyone speaks.
#[derive(Debug)]
pub struct GcsLink {
    pub socket: UdpSocket,
    pub default_peer: Option<SocketAddr>,
}

/// Counters of a run, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ServiceReport {
    pub sim_states: u64,
    pub actuator_retries: u64,
    /// States received twice (answered once).
    pub duplicate_states: u64,
    /// States that had a newer one queued behind them when read (real time, autopilot behind):
    /// they advance the mission but get no command; only the newest is answered.
    pub overtaken_states: u64,
    pub sim_decode: DecodeStats,
    pub gcs_decode: DecodeStats,
    pub waypoints_reached: u64,
    pub send_errors: u64,
    /// GCS frames refused by signing: unsigned, wrongly signed, replayed.
    pub signing_refused: SigningRefusals,
    /// Policy files loaded while flying, and refused.
    pub policy_swaps: u64,
    pub policy_refusals: u64,
    pub final_state: State,
    pub sim_time_usec: u64,
}

/// What the autopilot runs with besides its config, policy and links.
pub struct Options {
    /// The file the policy came from: watched, and a replacement flown from the next step on.
    pub policy_path: Option<std::path::PathBuf>,
    /// Where the flight is recorded. Default nowhere.
    pub recorder: Box<dyn Recorder>,
    /// MAVLink 2 signing on the GCS links: everything sent is signed; everything received but
    /// HEARTBEAT must be signed with this key (telemetry stays readable without it).
    pub signing: Option<SigningKey>,
    /// Where parameters and the mission survive a restart. Default none (nothing is kept).
    pub state: Option<StateDir>,
}

impl std::fmt::Debug for Options {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Options")
            .field("policy_path", &self.policy_path)
            .field("signing", &self.signing)
            .field("state", &self.state)
            .finish_non_exhaustive()
    }
}

impl Default for Options {
    fn default() -> Self {
        Self {
            policy_path: None,
            recorder: Box::new(NoRecorder),
            signing: None,
            state: None,
        }
    }
}

/// The wall clock for signatures, s since 1970.
fn unix_secs() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Runs the autopilot until `shutdown` resolves.
pub async fn run(
    config: AutopilotConfig,
    options: Options,
    policy: Box<dyn Policy>,
    sim: SimLink,
    gcs: Vec<GcsLink>,
    shutdown: impl Future<Output = ()>,
) -> ServiceReport {
    let timings = config.link;
    let system_id = config.mavlink.system_id;
    let default_peers = gcs.iter().map(|link| link.default_peer).collect();
    let mut autopilot = Autopilot::new(
        config,
        options,
        policy,
        default_peers,
        Instant::now().into_std(),
    );
    let mut sim_sender = Sender::new(system_id, COMPONENT_ID, None);
    let mut sockets: Vec<Arc<UdpSocket>> = Vec::new();
    let (tx, mut rx) = mpsc::channel::<(usize, Vec<u8>, SocketAddr)>(1024);
    let mut readers = tokio::task::JoinSet::new();
    for (index, spec) in gcs.into_iter().enumerate() {
        let socket = Arc::new(spec.socket);
        sockets.push(socket.clone());
        let tx = tx.clone();
        readers.spawn(async move {
            let mut buffer = vec![0u8; 2048];
            loop {
                match socket.recv_from(&mut buffer).await {
                    Ok((len, from)) => {
                        if tx
                            .send((index, buffer[..len].to_vec(), from))
                            .await
                            .is_err()
                        {
                            break;
                        }
                    }
                    Err(error) => tracing::debug!(link = index, %error, "receive failed"),
                }
            }
        });
    }
    drop(tx);

    let mut ticks = interval(Duration::from_millis(10));
    ticks.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut heartbeat = interval(Duration::from_secs(1));
    heartbeat.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let sim_retry = Duration::from_millis(timings.sim_retry_ms);
    let mut last_sim_tx = Instant::now();
    let mut sim_buffer = vec![0u8; 2048];
    tokio::pin!(shutdown);
    tracing::info!(policy = autopilot.policy.name(), sim = %sim.address, links = sockets.len(), "autopilot running");

    loop {
        let mut to_sim = None;
        tokio::select! {
            () = &mut shutdown => break,
            received = sim.socket.recv_from(&mut sim_buffer) => {
                let Ok((len, _from)) = received else { continue };
                // Everything already queued too: acting on the newest state only keeps a
                // backlog (after a stall, in real time) from turning into control latency.
                let mut states = Vec::new();
                let mut decode = |bytes: &[u8], stats: &mut DecodeStats| {
                    for frame in sitl_link::decode_datagram(bytes, stats) {
                        states.extend(sitl_link::parse_state(&frame.message));
                    }
                };
                decode(&sim_buffer[..len], &mut autopilot.sim_decode);
                while let Ok((len, _from)) = sim.socket.try_recv_from(&mut sim_buffer) {
                    decode(&sim_buffer[..len], &mut autopilot.sim_decode);
                }
                // A copy right behind its original (the sim re-sends on retries) is not newer.
                states.dedup_by_key(|(time_usec, _)| *time_usec);
                let last = states.len().saturating_sub(1);
                let now = Instant::now().into_std();
                for (index, (time_usec, values)) in states.into_iter().enumerate() {
                    let state = State::from_array(values);
                    to_sim = autopilot.on_sim_state(time_usec, state, index == last, now).or(to_sim);
                }
            }
            Some((index, bytes, from)) = rx.recv() => {
                let now = Instant::now().into_std();
                for frame in autopilot.gcs.receive(index, &bytes, from, now) {
                    autopilot.on_gcs_frame(index, frame, now);
                }
            }
            _ = heartbeat.tick() => {
                let beat = autopilot.snapshot().heartbeat();
                autopilot.gcs.push(gcs::Dest::All, beat.clone());
                // The sim answers a heartbeat with its state: how a flight (re)starts.
                to_sim = Some(beat);
            }
            _ = ticks.tick() => {
                autopilot.tick(Instant::now().into_std());
                if last_sim_tx.elapsed() >= sim_retry {
                    // Lockstep recovery: the state or our answer was lost; ask again.
                    if autopilot.last_actuator.is_some() {
                        autopilot.report.actuator_retries += 1;
                    }
                    to_sim = Some(
                        autopilot
                            .last_actuator
                            .map(|(t, thrusts)| sitl_link::actuator_message(t, [thrusts.left, thrusts.right]))
                            .unwrap_or_else(|| autopilot.snapshot().heartbeat()),
                    );
                }
            }
        }
        if let Some(message) = to_sim {
            last_sim_tx = Instant::now();
            let bytes = sim_sender.encode(&message, 0.0);
            if let Err(error) = sim.socket.send_to(&bytes, sim.address).await {
                autopilot.report.send_errors += 1;
                tracing::debug!(%error, "sim send failed");
            }
        }
        for datagram in autopilot.gcs.drain(unix_secs()) {
            for (link, peer) in datagram.to {
                if let Err(error) = sockets[link].send_to(&datagram.bytes, peer).await {
                    autopilot.report.send_errors += 1;
                    tracing::debug!(link, %peer, %error, "send failed");
                }
            }
        }
    }
    readers.abort_all();
    let mut report = autopilot.report.clone();
    report.final_state = autopilot.state;
    report.sim_time_usec = autopilot.sim_time_usec.unwrap_or(0);
    report.sim_decode = autopilot.sim_decode;
    report.gcs_decode = autopilot.gcs.decode;
    report.signing_refused = autopilot.gcs.signing_refused;
    let refused = report.signing_refused;
    tracing::info!(
        unsigned = refused.unsigned,
        bad_signature = refused.bad_signature,
        replayed = refused.replayed,
        "signing refusals"
    );
    tracing::info!(?report, "autopilot stopped");
    report
}
