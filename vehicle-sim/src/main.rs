//! `vehicle-sim`: the flight model as a MAVLink 2 peer over UDP.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use sitl_link::Endpoint;
use sitl_link::process::{main_with, shutdown_signal};
use vehicle_sim::SimConfig;
use vehicle_sim::service::{self, Mode, ServiceConfig};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "The 2D drone's flight model as a MAVLink simulator (UDP)"
)]
struct Cli {
    /// TOML with [model] and [world]; the seed's values when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Fly in a disturbed world: a preset (calm, breeze, gusty, noisy, sluggish, heavy,
    /// storm) or a TOML file of the [disturbances] table's fields; replaces the config's
    /// [disturbances] (docs/disturbances.md). The state sent is then what the sensors report,
    /// with the ground truth beside it.
    #[arg(long)]
    disturbances: Option<String>,
    /// Seed of the disturbances' draws (default: the table's `seed`, 0), as `trainer
    /// --disturbance-seed` takes it: the same seed is the same wind at the same step.
    #[arg(long)]
    disturbance_seed: Option<u64>,
    /// Where to listen for the autopilot (udpin:HOST:PORT; port 0 picks a free one). Default
    /// udpin:0.0.0.0:4560+instance.
    #[arg(long)]
    listen: Option<String>,
    /// Instance N of several, as PX4 SITL's `-i N`: listens on 4560+N (the autopilot of the
    /// same instance connects there). Default 0.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=253))]
    instance: u8,
    /// Step once per actuator message, deterministic [default], paced by --speed.
    #[arg(long, conflicts_with = "realtime")]
    lockstep: bool,
    /// Step at 100 Hz of wall time (times --speed), holding the last command.
    #[arg(long)]
    realtime: bool,
    /// Times real time. Lockstep: the pace (0: as fast as the autopilot answers, for
    /// benchmarks and tests); real time: the stepping rate (> 0). As PX4_SIM_SPEED_FACTOR.
    #[arg(long, env = "PX4_SIM_SPEED_FACTOR", default_value_t = 1.0)]
    speed: f64,
    /// Print the bound address as `listening on HOST:PORT` on stdout (for scripts and tests).
    #[arg(long)]
    print_address: bool,
}

fn main() -> ExitCode {
    main_with(|| run(Cli::parse()))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let mut sim = match &cli.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading config {}", path.display()))?;
            SimConfig::from_toml_str(&text).with_context(|| format!("config {}", path.display()))?
        }
        None => SimConfig::default(),
    };
    if let Some(arg) = &cli.disturbances {
        sim.disturbances = vehicle_sim::Disturbances::from_arg(arg)?;
    }
    if let Some(seed) = cli.disturbance_seed {
        sim.disturbances.seed = seed;
    }
    let listen = cli
        .listen
        .clone()
        .unwrap_or_else(|| format!("udpin:0.0.0.0:{}", 4560 + u16::from(cli.instance)));
    let address = match listen.parse::<Endpoint>()? {
        Endpoint::In(address) => address,
        Endpoint::Out(_) => {
            anyhow::bail!("--listen {listen}: the simulator listens; use udpin:")
        }
    };
    anyhow::ensure!(
        cli.speed.is_finite() && (cli.speed > 0.0 || (cli.speed == 0.0 && !cli.realtime)),
        "--speed {}: must be > 0 (or 0 in lockstep: as fast as possible)",
        cli.speed
    );
    let mode = if cli.realtime {
        Mode::Realtime { speed: cli.speed }
    } else {
        Mode::Lockstep
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let socket = tokio::net::UdpSocket::bind(address)
            .await
            .with_context(|| format!("binding {address}"))?;
        if cli.print_address {
            println!("listening on {}", socket.local_addr()?);
        }
        let config = ServiceConfig {
            lockstep_speed: cli.speed,
            system_id: cli.instance + 1,
            ..ServiceConfig::new(sim, mode)
        };
        service::run(socket, config, shutdown_signal()).await;
        Ok(())
    })
}
