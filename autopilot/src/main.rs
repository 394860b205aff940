//! `autopilot`: flies a policy on the sim link and serves GCS links, PX4-SITL style.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use autopilot::service::{self, AutopilotConfig, GcsLink, Recorder, SimLink};
use autopilot::ulog::UlogWriter;
use clap::Parser;
use policy::PolicySource;
use recording::{FlightLog, Sink};
use sitl_link::Endpoint;
use sitl_link::process::{main_with, shutdown_signal};
use sitl_link::signing::SigningKey;
use tokio::net::UdpSocket;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Autopilot for the 2D drone: policies, missions, MAVLink"
)]
struct Cli {
    /// TOML with [home], [geofence], [heuristic], [link]; defaults when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The vehicle's sensors, as a disturbances preset (`noisy`, `storm`) or file names them
    /// (its [sensors] part; replaces the config's [sensors]): with any noise the estimator
    /// runs between the sim's readings and the policy. Give it the vehicle-sim's
    /// --disturbances (docs/disturbances.md).
    #[arg(long)]
    sensors: Option<String>,
    /// `heuristic` (the seed's controller) or a policy file (JSON) from `trainer train`. A file
    /// is watched: replace it (rename or rewrite) and the new policy flies from then on.
    #[arg(long, default_value = "heuristic")]
    policy: String,
    /// Instance N of several, as PX4 SITL's `-i N`: system id N+1, the sim on 4560+N, the API
    /// link on 14540+N, the GCS link on 14550 (all instances share it). Default 0.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=253))]
    instance: Option<u8>,
    /// The simulator (udpout:HOST:PORT). Default udpout:127.0.0.1:4560+instance.
    #[arg(long)]
    sim: Option<String>,
    /// A GCS link; repeat for more. Default: udpout:127.0.0.1:14550 (GCS) and
    /// udpout:127.0.0.1:14540+instance (API, MAVSDK), as PX4 SITL. udpin:HOST:PORT listens
    /// instead.
    #[arg(long)]
    gcs: Vec<String>,
    /// Where parameters and the last accepted mission survive a restart (made if missing).
    /// Default: $XDG_STATE_HOME/learning-to-fly/instance-N (~/.local/state/...), one per
    /// instance as PX4 SITL's rootfs, outside any checkout.
    #[arg(long)]
    state_dir: Option<PathBuf>,
    /// MAVLink system id. Default: instance + 1 with --instance, else the config's
    /// [mavlink] system_id (1).
    #[arg(long)]
    sysid: Option<u8>,
    /// MAVLink 2 signing key file (64 hex digits, or a passphrase whose SHA-256 is the key):
    /// sign everything sent to GCS links, refuse unsigned commands and mission traffic.
    #[arg(long)]
    signing_key: Option<PathBuf>,
    /// Record the flight to this rerun file (.rrd); open it with `rerun FILE.rrd`.
    #[arg(long, conflicts_with = "rerun_connect")]
    rerun_save: Option<PathBuf>,
    /// Stream the flight to a running rerun viewer (default rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, num_args = 0..=1, default_missing_value = recording::DEFAULT_VIEWER)]
    rerun_connect: Option<String>,
    /// Log the GCS links' MAVLink traffic to this file, as MAVProxy and QGroundControl write a
    /// .tlog (read it with mavlogdump.py or MAVExplorer).
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Log the flight to this ULog file (.ulg), PX4's format with PX4's topic names (read it
    /// with pyulog, PlotJuggler or Flight Review).
    #[arg(long)]
    ulog: Option<PathBuf>,
}

fn main() -> ExitCode {
    main_with(|| run(Cli::parse()))
}

/// $XDG_STATE_HOME/learning-to-fly/instance-N, or ~/.local/state/learning-to-fly/instance-N.
fn default_state_dir(instance: u8) -> anyhow::Result<PathBuf> {
    let base = match std::env::var_os("XDG_STATE_HOME") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => {
            let home = std::env::var_os("HOME")
                .context("no HOME for the default state directory: pass --state-dir")?;
            PathBuf::from(home).join(".local").join("state")
        }
    };
    Ok(base
        .join("learning-to-fly")
        .join(format!("instance-{instance}")))
}

/// What the command line and its files say, all checked before a socket opens.
struct Setup {
    config: AutopilotConfig,
    policy: Box<dyn policy::Policy>,
    policy_path: Option<PathBuf>,
    signing: Option<SigningKey>,
    sim_address: SocketAddr,
    gcs: Vec<Endpoint>,
    state_dir: service::StateDir,
    sink: Option<Sink>,
    tlog: Option<PathBuf>,
    ulog: Option<PathBuf>,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let setup = setup(cli)?;
    // Multi-threaded: rerun's gRPC sink blocks while it flushes, which a current-thread
    // runtime forbids (it panics).
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(serve(setup))
}

/// Everything that can be wrong with the input is found here, before a socket opens.
fn setup(cli: Cli) -> anyhow::Result<Setup> {
    let mut config = match &cli.config {
        Some(path) => read_config(path)?,
        None => AutopilotConfig::default(),
    };
    if let Some(arg) = &cli.sensors {
        config.sensors = vehicle_sim::Disturbances::from_arg(arg)?.sensors;
    }
    let source = PolicySource::parse(&cli.policy);
    let policy = policy::load(&source, config.heuristic)?;
    let signing = cli
        .signing_key
        .as_deref()
        .map(read_signing_key)
        .transpose()?;
    let instance = u16::from(cli.instance.unwrap_or(0));
    let sim_spec = cli
        .sim
        .clone()
        .unwrap_or_else(|| format!("udpout:127.0.0.1:{}", 4560 + instance));
    let sim_address = match sim_spec.parse::<Endpoint>().context("--sim")? {
        Endpoint::Out(address) => address,
        Endpoint::In(_) => {
            anyhow::bail!("--sim {sim_spec}: the autopilot connects to the sim; use udpout:")
        }
    };
    let gcs_specs = if cli.gcs.is_empty() {
        vec![
            "udpout:127.0.0.1:14550".to_owned(),
            format!("udpout:127.0.0.1:{}", 14540 + instance),
        ]
    } else {
        cli.gcs.clone()
    };
    if let Some(system_id) = cli.sysid.or(cli.instance.map(|n| n + 1)) {
        anyhow::ensure!(system_id >= 1, "--sysid 0: must be in 1-254");
        config.mavlink.system_id = system_id;
    }
    let state_dir = match &cli.state_dir {
        Some(dir) => dir.clone(),
        None => default_state_dir(cli.instance.unwrap_or(0))?,
    };
    let state_dir = service::StateDir::open(&state_dir)?;
    let gcs = gcs_specs
        .iter()
        .map(|s| s.parse::<Endpoint>().with_context(|| format!("--gcs {s}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let sink = match (cli.rerun_save, cli.rerun_connect) {
        (Some(path), _) => Some(Sink::Save(path)),
        (None, Some(url)) => Some(Sink::Connect(url)),
        (None, None) => None,
    };
    Ok(Setup {
        config,
        policy,
        policy_path: source.path().map(PathBuf::from),
        signing,
        sim_address,
        gcs,
        state_dir,
        sink,
        tlog: cli.tlog,
        ulog: cli.ulog,
    })
}

/// A log file, buffered.
fn create(path: &Path, what: &str) -> anyhow::Result<std::io::BufWriter<std::fs::File>> {
    let file = std::fs::File::create(path)
        .with_context(|| format!("creating {what} {}", path.display()))?;
    Ok(std::io::BufWriter::new(file))
}

fn read_config(path: &Path) -> anyhow::Result<AutopilotConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading config {}", path.display()))?;
    AutopilotConfig::from_toml_str(&text).with_context(|| format!("config {}", path.display()))
}

fn read_signing_key(path: &Path) -> anyhow::Result<SigningKey> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading signing key {}", path.display()))?;
    SigningKey::from_file_text(&text).with_context(|| format!("signing key {}", path.display()))
}

/// Binds the links, opens the recording, and runs the service until SIGINT or SIGTERM.
async fn serve(setup: Setup) -> anyhow::Result<()> {
    let any: SocketAddr = "0.0.0.0:0".parse()?;
    let sim_socket = UdpSocket::bind(any).await.context("binding the sim link")?;
    let mut gcs = Vec::new();
    for endpoint in setup.gcs {
        let (bind, default_peer) = match endpoint {
            Endpoint::In(address) => (address, None),
            Endpoint::Out(address) => (any, Some(address)),
        };
        let socket = UdpSocket::bind(bind)
            .await
            .with_context(|| format!("binding {endpoint}"))?;
        tracing::info!(%endpoint, local = %socket.local_addr()?, "GCS link");
        gcs.push(GcsLink {
            socket,
            default_peer,
        });
    }
    let sim = SimLink {
        socket: sim_socket,
        address: setup.sim_address,
    };
    let mut recorders: Vec<Box<dyn Recorder>> = Vec::new();
    if let Some(sink) = setup.sink {
        recorders.push(Box::new(
            FlightLog::open("learning_to_fly_autopilot", &sink, &setup.config.geofence)
                .with_context(|| format!("rerun {sink:?}"))?,
        ));
    }
    if let Some(path) = &setup.ulog {
        let writer = UlogWriter::new(create(path, "ULog")?, "learning-to-fly autopilot")
            .with_context(|| format!("writing ULog {}", path.display()))?;
        recorders.push(Box::new(service::UlogRecorder::new(writer)));
    }
    let recorder: Box<dyn Recorder> = match recorders.len() {
        0 => Box::new(service::NoRecorder),
        1 => recorders.remove(0),
        _ => Box::new(service::Recorders(recorders)),
    };
    let tlog = match &setup.tlog {
        Some(path) => Some(Box::new(create(path, "tlog")?) as Box<dyn std::io::Write + Send>),
        None => None,
    };
    let options = service::Options {
        state_dir: Some(setup.state_dir),
        policy_path: setup.policy_path,
        recorder,
        signing: setup.signing,
        tlog,
    };
    let policy = setup.policy;
    service::run(setup.config, options, policy, sim, gcs, shutdown_signal()).await;
    Ok(())
}
