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
//! - [`state_dir`]: the state directory (parameters and the mission, across restarts).
//! - `autopilot`: the state the parts share, and what sim states, GCS frames, commands and
//!   the clock do to it.
//!
//! This file is the wiring: one task owns the `Autopilot` and reacts to a state from the sim
//! (run the mission and the policy, answer with actuators), a datagram from a GCS (through a
//! bounded channel from one reader task per link), and wall-clock ticks; each arm of its loop
//! is one call.
//!
//! Conventions (docs/sitl.md): system 1, component 1, MAVLink 2 out, v1 and v2 in; target 0 is
//! addressed to us; each GCS link answers the peer it last heard from.

mod autopilot;
pub mod commander;
pub mod config;
pub mod gcs;
pub mod mission_link;
pub mod params;
pub mod policy_watch;
pub mod recorder;
pub mod state_dir;
pub mod telemetry;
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
use sitl_link::{DecodeStats, MavMessage, Sender};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;
use tokio::time::{Instant, MissedTickBehavior, interval};
use vehicle_sim::State;

use self::autopilot::Autopilot;
pub use self::commander::{FORCE_DISARM, FlightMode, px4};
pub use self::config::{AutopilotConfig, Failsafe, GcsLostAction, LinkTimings};
pub use self::gcs::SigningRefusals;
pub use self::policy_watch::POLICY_POLL;
pub use self::recorder::{NoRecorder, Recorder, Recorders, UlogRecorder};
pub use self::state_dir::StateDir;
use crate::tlog::TlogWriter;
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
    pub state_dir: Option<StateDir>,
    /// Where the GCS links' traffic is logged as a tlog (`--tlog`). Default nowhere.
    pub tlog: Option<Box<dyn std::io::Write + Send>>,
}

impl std::fmt::Debug for Options {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Options")
            .field("policy_path", &self.policy_path)
            .field("signing", &self.signing)
            .field("state_dir", &self.state_dir)
            .field("tlog", &self.tlog.is_some())
            .finish_non_exhaustive()
    }
}

impl Default for Options {
    fn default() -> Self {
        Self {
            policy_path: None,
            recorder: Box::new(NoRecorder),
            signing: None,
            state_dir: None,
            tlog: None,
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
    mut options: Options,
    policy: Box<dyn Policy>,
    sim: SimLink,
    gcs: Vec<GcsLink>,
    shutdown: impl Future<Output = ()>,
) -> ServiceReport {
    let tlog = options.tlog.take().map(TlogWriter::new);
    let retry = Duration::from_millis(config.link.sim_retry_ms);
    let system_id = config.mavlink.system_id;
    let default_peers = gcs.iter().map(|link| link.default_peer).collect();
    let now = Instant::now().into_std();
    let autopilot = Autopilot::new(config, options, policy, default_peers, now);
    let (sockets, mut rx, mut readers) = spawn_readers(gcs);
    let mut wiring = Wiring {
        autopilot,
        sim,
        sim_sender: Sender::new(system_id, COMPONENT_ID, None),
        sim_buffer: vec![0u8; 2048],
        sim_retry: retry,
        last_sim_tx: Instant::now(),
        sockets,
        tlog,
    };
    let mut ticks = interval(Duration::from_millis(10));
    ticks.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut heartbeat = interval(Duration::from_secs(1));
    heartbeat.set_missed_tick_behavior(MissedTickBehavior::Delay);
    tokio::pin!(shutdown);
    tracing::info!(policy = wiring.autopilot.policy_name(), sim = %wiring.sim.address, links = wiring.sockets.len(), "autopilot running");
    loop {
        let to_sim = tokio::select! {
            () = &mut shutdown => break,
            received = wiring.sim.socket.recv_from(&mut wiring.sim_buffer) => {
                let Ok((len, _from)) = received else { continue };
                wiring.on_sim_datagram(len)
            }
            Some((index, bytes, from)) = rx.recv() => {
                wiring.on_gcs_datagram(index, &bytes, from);
                None
            }
            _ = heartbeat.tick() => Some(wiring.autopilot.heartbeat()),
            _ = ticks.tick() => wiring.on_tick(),
        };
        wiring.send(to_sim).await;
    }
    readers.abort_all();
    wiring.finish_tlog();
    let report = wiring.autopilot.finish();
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

/// A datagram from GCS link `index` and its sender.
type GcsDatagram = (usize, Vec<u8>, SocketAddr);

/// One reader task per GCS link, each feeding the bounded channel; the sockets, shared for
/// sending.
fn spawn_readers(
    gcs: Vec<GcsLink>,
) -> (
    Vec<Arc<UdpSocket>>,
    mpsc::Receiver<GcsDatagram>,
    tokio::task::JoinSet<()>,
) {
    let mut sockets: Vec<Arc<UdpSocket>> = Vec::new();
    let (tx, rx) = mpsc::channel::<GcsDatagram>(1024);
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
    (sockets, rx, readers)
}

/// The autopilot and its sockets: what the loop's arms call.
struct Wiring {
    autopilot: Autopilot,
    sim: SimLink,
    sim_sender: Sender,
    sim_buffer: Vec<u8>,
    sim_retry: Duration,
    last_sim_tx: Instant,
    sockets: Vec<Arc<UdpSocket>>,
    tlog: Option<TlogWriter<Box<dyn std::io::Write + Send>>>,
}

/// The wall clock of a tlog, us since 1970.
fn unix_usec() -> u64 {
    (unix_secs() * 1e6) as u64
}

impl Wiring {
    /// A datagram from GCS link `index`: logged, then handed to the autopilot.
    fn on_gcs_datagram(&mut self, index: usize, bytes: &[u8], from: SocketAddr) {
        self.tlog_write(|tlog| tlog.received(bytes, unix_usec()));
        self.autopilot
            .on_gcs_datagram(index, bytes, from, Instant::now().into_std());
    }

    /// Writes to the tlog; on a failure says so once and stops logging (the flight goes on).
    fn tlog_write(
        &mut self,
        write: impl FnOnce(&mut TlogWriter<Box<dyn std::io::Write + Send>>) -> std::io::Result<()>,
    ) {
        if let Some(tlog) = self.tlog.as_mut()
            && let Err(error) = write(tlog)
        {
            tracing::error!(%error, "tlog write failed; no more traffic is logged");
            self.tlog = None;
        }
    }

    /// Flushes the tlog at the end of the run.
    fn finish_tlog(&mut self) {
        self.tlog_write(TlogWriter::flush);
    }

    /// A datagram of `len` bytes from the sim (in `sim_buffer`), and every one queued behind
    /// it: the answer to the newest state.
    fn on_sim_datagram(&mut self, len: usize) -> Option<MavMessage> {
        let mut states = self.autopilot.decode_states(&self.sim_buffer[..len]);
        while let Ok((len, _from)) = self.sim.socket.try_recv_from(&mut self.sim_buffer) {
            states.extend(self.autopilot.decode_states(&self.sim_buffer[..len]));
        }
        self.autopilot
            .on_sim_states(states, Instant::now().into_std())
    }

    /// The 10 ms tick: the autopilot's clock, and a retry when the sim has been quiet.
    fn on_tick(&mut self) -> Option<MavMessage> {
        self.autopilot.tick(Instant::now().into_std());
        (self.last_sim_tx.elapsed() >= self.sim_retry).then(|| self.autopilot.sim_retry())
    }

    /// Sends `to_sim` (if any) and everything the GCS outbox holds.
    async fn send(&mut self, to_sim: Option<MavMessage>) {
        if let Some(message) = to_sim {
            self.last_sim_tx = Instant::now();
            let bytes = self.sim_sender.encode(&message, 0.0);
            if let Err(error) = self.sim.socket.send_to(&bytes, self.sim.address).await {
                self.autopilot.count_send_error();
                tracing::debug!(%error, "sim send failed");
            }
        }
        for datagram in self.autopilot.gcs_mut().drain(unix_secs()) {
            if !datagram.to.is_empty() {
                self.tlog_write(|tlog| tlog.sent(&datagram.bytes, unix_usec()));
            }
            for (link, peer) in datagram.to {
                if let Err(error) = self.sockets[link].send_to(&datagram.bytes, peer).await {
                    self.autopilot.count_send_error();
                    tracing::debug!(link, %peer, %error, "send failed");
                }
            }
        }
    }
}
