//! Shared helpers of the end-to-end tests: the real binaries on free ports, the Python
//! scripts in the pinned venv, temporary files.

#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A built binary of the workspace (`scripts/test` builds them before testing).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: build the binaries first (`cargo build --workspace --bins`, as scripts/test does)",
        path.display()
    );
    path
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("repo root")
        .to_path_buf()
}

/// A shipped policy file, `policies/<name>.json`.
pub fn shipped_policy(name: &str) -> String {
    let path = repo().join("policies").join(format!("{name}.json"));
    assert!(
        path.exists(),
        "{} is missing (scripts/train-policies makes it)",
        path.display()
    );
    path.to_str().expect("UTF-8 path").to_owned()
}

/// The Python of the pinned venv (`SITL_PYTHON`, set by scripts/test).
pub fn python() -> PathBuf {
    let path = std::env::var_os("SITL_PYTHON").map(PathBuf::from).expect(
        "SITL_PYTHON is not set: run the tests with scripts/test, which makes the venv of gcs-scripts/requirements.txt",
    );
    assert!(
        path.exists(),
        "SITL_PYTHON={} does not exist",
        path.display()
    );
    path
}

/// A UDP port free right now on 127.0.0.1 (the OS picks it).
pub fn free_udp_port() -> u16 {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind an ephemeral port");
    socket.local_addr().expect("local address").port()
}

/// A fresh directory for one test's files.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sitl-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// Kills the child when dropped, so a failing test leaves no process behind.
pub struct Guard(pub Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// vehicle-sim (lockstep) and autopilot on free ports, with `gcs_links` GCS links.
/// Starts vehicle-sim on a free port with `args` added; returns it and its port.
pub fn start_sim(args: &[&str]) -> (Guard, u16) {
    let mut sim = Command::new(bin("vehicle-sim"))
        .args(["--listen", "udpin:127.0.0.1:0", "--print-address"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start vehicle-sim");
    let stdout = sim.stdout.take().expect("sim stdout");
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("sim prints its address");
    let port: u16 = line
        .trim()
        .rsplit(':')
        .next()
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("unexpected first line from vehicle-sim: {line:?}"));
    (Guard(sim), port)
}

pub struct Stack {
    pub sim_port: u16,
    pub gcs_ports: Vec<u16>,
    pub autopilot: Guard,
    pub sim: Guard,
}

impl Stack {
    pub fn start(policy: &str, gcs_links: usize) -> Stack {
        Self::start_with(policy, gcs_links, &[])
    }

    pub fn start_with(policy: &str, gcs_links: usize, sim_args: &[&str]) -> Stack {
        Self::start_full(policy, gcs_links, sim_args, &[])
    }

    pub fn start_full(
        policy: &str,
        gcs_links: usize,
        sim_args: &[&str],
        autopilot_args: &[&str],
    ) -> Stack {
        Self::start_logged(policy, gcs_links, sim_args, autopilot_args, None)
    }

    /// As [`Stack::start_full`], with the autopilot's log (stderr) written to `log`.
    pub fn start_logged(
        policy: &str,
        gcs_links: usize,
        sim_args: &[&str],
        autopilot_args: &[&str],
        log: Option<&Path>,
    ) -> Stack {
        let (sim, sim_port) = start_sim(sim_args);
        let gcs_ports: Vec<u16> = (0..gcs_links).map(|_| free_udp_port()).collect();
        let mut autopilot = Command::new(bin("autopilot"));
        autopilot.args([
            "--sim",
            &format!("udpout:127.0.0.1:{sim_port}"),
            "--policy",
            policy,
        ]);
        for port in &gcs_ports {
            autopilot.args(["--gcs", &format!("udpout:127.0.0.1:{port}")]);
        }
        autopilot.args(autopilot_args);
        let stderr = match log {
            Some(path) => Stdio::from(std::fs::File::create(path).expect("create the log file")),
            None => Stdio::null(),
        };
        let autopilot = Guard(
            autopilot
                .stdout(Stdio::null())
                .stderr(stderr)
                .spawn()
                .expect("start autopilot"),
        );
        Stack {
            sim_port,
            gcs_ports,
            autopilot,
            sim,
        }
    }

    /// Stops the autopilot as a user would (SIGTERM) and waits for it to exit cleanly.
    pub fn stop_autopilot(&mut self) -> std::process::ExitStatus {
        let pid = self.autopilot.0.id().to_string();
        let sent = Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .expect("run kill");
        assert!(sent.success(), "kill -TERM {pid}");
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = self.autopilot.0.try_wait().expect("poll autopilot") {
                return status;
            }
            assert!(
                Instant::now() < deadline,
                "autopilot did not stop within 10 s of SIGTERM"
            );
            // Polling a child process: there is no message to await here.
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn connect(&self, link: usize) -> String {
        format!("udpin:127.0.0.1:{}", self.gcs_ports[link])
    }
}

/// What a rerun recording holds: rows per entity path (via tests/scripts/rrd_summary.py and
/// the pinned rerun-sdk).
pub fn recording_rows(path: &Path) -> std::collections::BTreeMap<String, u64> {
    let out = Command::new(python())
        .arg(repo().join("tests").join("scripts").join("rrd_summary.py"))
        .arg(path)
        .output()
        .expect("run rrd_summary.py");
    assert!(out.status.success(), "{}", describe(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON summary");
    summary["rows"]
        .as_object()
        .expect("rows")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap_or(0)))
        .collect()
}

/// Runs a gcs-scripts script to completion (or `timeout`), returning its output.
pub fn script(name: &str, args: &[&str], timeout: Duration) -> Output {
    let child = spawn_script(name, args);
    wait_with_timeout(child, timeout)
}

pub fn spawn_script(name: &str, args: &[&str]) -> Child {
    Command::new(python())
        .arg(repo().join("gcs-scripts").join(name))
        .args(args)
        .current_dir(repo().join("gcs-scripts"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start python")
}

pub fn wait_with_timeout(mut child: Child, timeout: Duration) -> Output {
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait().expect("poll child") {
            Some(_) => return child.wait_with_output().expect("collect output"),
            None if Instant::now() >= deadline => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("collect output");
                panic!(
                    "script timed out after {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            // Polling a child process: there is no message to await here.
            None => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// stdout and stderr, for assertion messages.
pub fn describe(out: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The `seq=` of every `reached` line, in order.
pub fn reached_seqs(text: &str) -> Vec<u32> {
    text.lines()
        .filter_map(|l| l.strip_prefix("reached seq="))
        .filter_map(|rest| rest.split_whitespace().next()?.parse().ok())
        .collect()
}

/// The count of a `window 120.00s: N reached` line (upload_mission.py --sim-seconds 120).
pub fn window_hits(text: &str) -> u64 {
    text.lines()
        .find_map(|l| l.strip_prefix("window 120.00s: "))
        .and_then(|rest| rest.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no window line in:\n{text}"))
}

/// Writes a waypoint CSV (`x,y`).
pub fn waypoints_csv(dir: &Path, name: &str, points: &[(f64, f64)]) -> PathBuf {
    let mut text = String::from("x,y\n");
    for (x, y) in points {
        text.push_str(&format!("{x},{y}\n"));
    }
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write waypoints");
    path
}

/// A UDP socket on 127.0.0.1:`port` (0: a free one) whose reads give up after 200 ms, so
/// wait loops can check their deadline.
pub fn local_socket(port: u16) -> UdpSocket {
    let socket = UdpSocket::bind(("127.0.0.1", port)).expect("bind a local UDP port");
    socket
        .set_read_timeout(Some(Duration::from_millis(200)))
        .expect("read timeout");
    socket
}

/// Flies `targets` (a CSV) with upload_mission.py for a window of `sim_secs` of sim time and
/// returns the script's output (see [`window_hits`]).
pub fn fly_window(stack: &Stack, targets: &Path, sim_secs: u32) -> Output {
    script(
        "upload_mission.py",
        &[
            targets.to_str().expect("a UTF-8 path"),
            "--connect",
            &stack.connect(0),
            "--sim-seconds",
            &sim_secs.to_string(),
            "--timeout",
            "200",
        ],
        Duration::from_secs(240),
    )
}

/// A minimal GCS in Rust (the workspace's own codec) for protocol-level checks.
pub struct GcsClient {
    pub socket: UdpSocket,
    pub autopilot: Option<std::net::SocketAddr>,
    pub stats: vehicle_sim::link::DecodeStats,
    sequence: u8,
}

impl GcsClient {
    /// Listens on `port`, where the autopilot's GCS link sends (udpin semantics).
    pub fn listen(port: u16) -> GcsClient {
        let socket = local_socket(port);
        GcsClient {
            socket,
            autopilot: None,
            stats: Default::default(),
            sequence: 0,
        }
    }

    /// Talks first, to `peer` (udpout semantics), from a free port.
    pub fn talk_to(peer: std::net::SocketAddr) -> GcsClient {
        let mut client = Self::listen(0);
        client.autopilot = Some(peer);
        client
    }

    pub fn send(&mut self, message: &vehicle_sim::link::MavMessage) {
        let bytes = self.encode(message);
        self.send_raw(&bytes);
    }

    pub fn encode(&mut self, message: &vehicle_sim::link::MavMessage) -> Vec<u8> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mavlink::MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: self.sequence,
        };
        vehicle_sim::link::encode(mavlink::MavlinkVersion::V2, header, message)
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        let to = self
            .autopilot
            .expect("heard from the autopilot first (wait_for)");
        self.socket.send_to(bytes, to).expect("send");
    }

    /// The text of the first STATUSTEXT starting with `prefix`, within `timeout`.
    pub fn statustext_starting(&mut self, prefix: &str, timeout: Duration) -> String {
        self.wait_for(timeout, |m| match m {
            vehicle_sim::link::MavMessage::STATUSTEXT(s) => {
                let text = s.text.to_str().unwrap_or("").to_owned();
                text.starts_with(prefix).then_some(text)
            }
            _ => None,
        })
        .unwrap_or_else(|| panic!("no STATUSTEXT starting {prefix:?} within {timeout:?}"))
    }

    /// The first message for which `pick` returns Some, within `timeout`.
    pub fn wait_for<T>(
        &mut self,
        timeout: Duration,
        mut pick: impl FnMut(&vehicle_sim::link::MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = Instant::now() + timeout;
        let mut buffer = [0u8; 2048];
        while Instant::now() < deadline {
            let Ok((n, from)) = self.socket.recv_from(&mut buffer) else {
                continue;
            };
            self.autopilot = Some(from);
            for frame in vehicle_sim::link::decode_datagram(&buffer[..n], &mut self.stats) {
                if let Some(found) = pick(&frame.message) {
                    return Some(found);
                }
            }
        }
        None
    }
}

/// A TCP port free right now on 127.0.0.1.
pub fn free_tcp_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind an ephemeral port");
    listener.local_addr().expect("local address").port()
}

/// Waits until something accepts TCP connections on the port (a server that just started).
pub fn wait_for_tcp(port: u16) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            Instant::now() < deadline,
            "nothing listens on port {port} after 30 s"
        );
        // Polling a port that has no other way to announce itself.
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// SIGINT (as Ctrl-C) and wait for the process to exit.
pub fn interrupt_and_wait(child: &mut Child) {
    let pid = child.id().to_string();
    let _ = Command::new("kill").args(["-INT", &pid]).status();
    let deadline = Instant::now() + Duration::from_secs(10);
    while child.try_wait().ok().flatten().is_none() {
        assert!(
            Instant::now() < deadline,
            "process {pid} still running 10 s after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}
