//! `sitl-bench`: speed figures of the SITL stack, measured on the real binaries.
//!
//! - `sitl-bench lockstep [--secs 5] [--policy P] [--speed F]`: vehicle-sim (lockstep) +
//!   autopilot, flown flat out (`--speed 0`, the default here) or paced at F times real time;
//!   watches LOCAL_POSITION_NED on a GCS link and reports sim seconds per wall second (and so
//!   the wall time of the benchmark's 120 s flight).
//! - `sitl-bench realtime [--secs 10] [--speed F]`: vehicle-sim stepping on the wall clock (100
//!   Hz at F = 1), this program as its autopilot; reports sim seconds per wall second and the
//!   period of the state messages as received (mean, p50, p99, max deviation).
//!
//! The last line of each is `factor F` (sim seconds per wall second), for tests/tests/bench.rs.
//!
//! Build first: `cargo build --release --workspace --bins`; run from the same target dir.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use mavlink::{MavHeader, MavlinkVersion};
use sitl_link::{self as link, DecodeStats, MavMessage};

fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let path = exe.parent().context("bin dir")?.join(name);
    anyhow::ensure!(
        path.exists(),
        "{} missing: cargo build --release --workspace --bins",
        path.display()
    );
    Ok(path)
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_sim(extra: &[&str]) -> anyhow::Result<(Kill, u16)> {
    let mut child = Command::new(sibling("vehicle-sim")?)
        .args(["--listen", "udpin:127.0.0.1:0", "--print-address"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()?;
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().context("stdout")?),
        &mut line,
    )?;
    let port = line.trim().rsplit(':').next().context("address")?.parse()?;
    Ok((Kill(child), port))
}

fn arg(args: &[String], name: &str, default: &str) -> String {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
        .unwrap_or_else(|| default.to_owned())
}

fn lockstep(secs: f64, policy: &str, speed: &str) -> anyhow::Result<()> {
    // By default as fast as possible: the figure is the link's speed, not a pace.
    let (_sim, port) = start_sim(&["--speed", speed])?;
    let gcs = UdpSocket::bind("127.0.0.1:0")?;
    let gcs_port = gcs.local_addr()?.port();
    // A state directory of its own, removed at the end, so the benchmark keeps nothing.
    let state_parent = tempfile::Builder::new()
        .prefix("sitl-bench-state-")
        .tempdir()?;
    let state = state_parent.path().join("state");
    let _autopilot = Kill(
        Command::new(sibling("autopilot")?)
            .arg("--state-dir")
            .arg(&state)
            .args([
                "--sim",
                &format!("udpout:127.0.0.1:{port}"),
                "--policy",
                policy,
            ])
            .args(["--gcs", &format!("udpout:127.0.0.1:{gcs_port}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()?,
    );
    gcs.set_read_timeout(Some(Duration::from_millis(500)))?;
    let mut buffer = [0u8; 2048];
    let mut stats = DecodeStats::default();
    let mut first: Option<(Instant, u32)> = None;
    let mut last = None;
    let deadline = Instant::now() + Duration::from_secs_f64(secs + 5.0);
    while Instant::now() < deadline {
        let Ok((n, _)) = gcs.recv_from(&mut buffer) else {
            continue;
        };
        for frame in link::decode_datagram(&buffer[..n], &mut stats) {
            if let MavMessage::LOCAL_POSITION_NED(p) = frame.message {
                let now = Instant::now();
                match first {
                    None if p.time_boot_ms > 0 => first = Some((now, p.time_boot_ms)),
                    Some((t0, _)) if now.duration_since(t0).as_secs_f64() >= secs => {
                        last = Some((now, p.time_boot_ms));
                    }
                    _ => {}
                }
            }
        }
        if last.is_some() {
            break;
        }
    }
    let ((t0, ms0), (t1, ms1)) = (
        first.context("no telemetry")?,
        last.context("telemetry stopped")?,
    );
    let wall = t1.duration_since(t0).as_secs_f64();
    let sim = f64::from(ms1 - ms0) / 1000.0;
    let factor = sim / wall;
    println!(
        "lockstep at --speed {speed}, policy {policy}: {sim:.1} sim s in {wall:.2} wall s = {factor:.2}x real time"
    );
    println!(
        "  a 120 s benchmark flight: {:.2} s wall, {:.0} steps/s",
        120.0 / factor,
        factor * 100.0
    );
    println!("factor {factor:.4}");
    Ok(())
}

fn realtime(secs: f64, speed: &str) -> anyhow::Result<()> {
    let (_sim, port) = start_sim(&["--realtime", "--speed", speed])?;
    let period_ms = 10.0 / speed.parse::<f64>().context("--speed")?;
    let socket = UdpSocket::bind("127.0.0.1:0")?;
    let sim = format!("127.0.0.1:{port}");
    let header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let hello = link::encode(
        MavlinkVersion::V2,
        header,
        &link::actuator_message(0, [0.5, 0.5]),
    );
    socket.send_to(&hello, &sim)?;
    socket.set_read_timeout(Some(Duration::from_millis(500)))?;
    let mut buffer = [0u8; 2048];
    let mut stats = DecodeStats::default();
    let mut arrivals = Vec::new();
    let mut sim_usec = Vec::new();
    let end = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < end {
        let Ok((n, _)) = socket.recv_from(&mut buffer) else {
            socket.send_to(&hello, &sim)?;
            continue;
        };
        let now = Instant::now();
        for frame in link::decode_datagram(&buffer[..n], &mut stats) {
            if let Some((time_usec, _)) = link::parse_state(&frame.message) {
                arrivals.push(now);
                sim_usec.push(time_usec);
                // Answer like an autopilot would (the sim holds the last command).
                let reply = link::encode(
                    MavlinkVersion::V2,
                    header,
                    &link::actuator_message(time_usec, [0.5, 0.5]),
                );
                socket.send_to(&reply, &sim)?;
            }
        }
    }
    anyhow::ensure!(
        arrivals.len() > 100,
        "only {} states received",
        arrivals.len()
    );
    let mut deviations_ms: Vec<f64> = arrivals
        .windows(2)
        .map(|w| (w[1].duration_since(w[0]).as_secs_f64() * 1000.0 - period_ms).abs())
        .collect();
    let periods = deviations_ms.len();
    let mean_period_ms = arrivals[arrivals.len() - 1]
        .duration_since(arrivals[0])
        .as_secs_f64()
        * 1000.0
        / periods as f64;
    deviations_ms.sort_by(f64::total_cmp);
    let pick = |q: f64| deviations_ms[((periods as f64 - 1.0) * q).round() as usize];
    let wall_secs = arrivals[arrivals.len() - 1]
        .duration_since(arrivals[0])
        .as_secs_f64();
    let factor = (sim_usec[sim_usec.len() - 1] - sim_usec[0]) as f64 / 1e6 / wall_secs;
    println!(
        "real time at --speed {speed} ({period_ms} ms steps): {periods} periods, mean {mean_period_ms:.3} ms, {factor:.3}x real time"
    );
    println!(
        "  |period - {period_ms} ms|: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        pick(0.5),
        pick(0.99),
        pick(1.0)
    );
    println!("factor {factor:.4}");
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let secs: f64 = arg(&args, "--secs", "5").parse().context("--secs")?;
    match args.get(1).map(String::as_str) {
        Some("lockstep") => lockstep(
            secs,
            &arg(&args, "--policy", "heuristic"),
            &arg(&args, "--speed", "0"),
        ),
        Some("realtime") => realtime(secs, &arg(&args, "--speed", "1")),
        _ => {
            anyhow::bail!("usage: sitl-bench lockstep|realtime [--secs S] [--speed F] [--policy P]")
        }
    }
}
