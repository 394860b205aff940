//! The end-to-end test harness, one library for every test binary in `tests/tests`: the real
//! binaries on free ports ([`Stack`]), the Python scripts in the pinned venv ([`upload`],
//! [`script`]), a minimal GCS ([`GcsClient`]) and a fake autopilot for the sim link
//! ([`FakeAutopilot`]), target sets ([`target_set`]) and temporary files.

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

/// A UDP port on 127.0.0.1 for a listener that starts later (a GCS the autopilot sends to).
///
/// Handing over an OS-chosen port means binding, dropping and letting the listener rebind it,
/// and in between any `bind(0)` (another test's sim link, a script's socket) may be given the
/// same port. So the port comes from below the kernel's ephemeral range, which `bind(0)` never
/// hands out, and no port is handed out twice by this process ([`handed_out_port`]).
pub fn free_udp_port() -> u16 {
    handed_out_port(|port| UdpSocket::bind(("127.0.0.1", port)).is_ok())
}

/// The first port below the ephemeral range, from an offset by process id (so concurrent test
/// processes start apart), that this process never handed out and `free` says is free.
fn handed_out_port(free: impl Fn(u16) -> bool) -> u16 {
    use std::sync::Mutex;
    static HANDED_OUT: Mutex<Vec<u16>> = Mutex::new(Vec::new());
    let ephemeral_low: u16 = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|range| range.split_whitespace().next()?.parse().ok())
        .unwrap_or(32768);
    let low = 10_000u16.min(ephemeral_low / 2);
    let span = u32::from(ephemeral_low - low);
    let start = (std::process::id() * 97) % span;
    let mut handed_out = HANDED_OUT.lock().unwrap_or_else(|e| e.into_inner());
    (0..span)
        .map(|i| low + ((start + i) % span) as u16)
        .find(|port| !handed_out.contains(port) && free(*port))
        .inspect(|port| handed_out.push(*port))
        .expect("a free port below the ephemeral range")
}

/// A fresh folder for one test's files, removed (with everything in it) when dropped; it
/// derefs to its path. Declare it before the processes that use it, so they stop first.
#[derive(Debug)]
pub struct TestDir(tempfile::TempDir);

impl std::ops::Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.0.path()
    }
}

impl AsRef<Path> for TestDir {
    fn as_ref(&self) -> &Path {
        self.0.path()
    }
}

/// A fresh [`TestDir`] named after the test (`sitl-NAME-XXXXXX` in the temp folder).
pub fn temp_dir(name: &str) -> TestDir {
    TestDir(
        tempfile::Builder::new()
            .prefix(&format!("sitl-{name}-"))
            .tempdir()
            .expect("create a temp dir"),
    )
}

/// `--state-dir` in `dir` for one autopilot: every autopilot a test starts keeps its state
/// in a test folder, never in the clone or the user's state directory.
pub fn state_dir_args(dir: &Path) -> [String; 2] {
    [
        "--state-dir".to_owned(),
        dir.join("state").to_str().expect("a UTF-8 path").to_owned(),
    ]
}

/// Kills the child when dropped, so a failing test leaves no process behind.
#[derive(Debug)]
pub struct Guard(pub Child);

impl Drop for Guard {
    fn drop(&mut self) {
        // The whole group when the child leads one (see interrupt_and_wait), so a launcher's
        // children do not outlive a failed test; otherwise that kill finds no group.
        let pid = self.0.id().to_string();
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{pid}")])
            .stderr(Stdio::null())
            .status();
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts vehicle-sim on a free port with `args` added; returns it and its port. Lockstep runs
/// as fast as possible (`--speed 0`) unless `args` say otherwise.
pub fn start_sim(args: &[&str]) -> (Guard, u16) {
    let paced = args.iter().any(|a| *a == "--speed" || *a == "--realtime");
    let mut sim = Command::new(bin("vehicle-sim"))
        .args(["--listen", "udpin:127.0.0.1:0", "--print-address"])
        .args(if paced {
            &[][..]
        } else {
            &["--speed", "0"][..]
        })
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

/// vehicle-sim (lockstep unless told otherwise) and the autopilot on free ports.
#[derive(Debug)]
pub struct Stack {
    pub sim_port: u16,
    pub gcs_ports: Vec<u16>,
    pub autopilot: Guard,
    pub sim: Guard,
    /// The autopilot's state directory's folder; dropped after the processes (field order).
    _state: TestDir,
}

/// How to start a [`Stack`]: `Stack::builder(policy)`, then what differs from the defaults
/// (one GCS link, no extra arguments, the autopilot's log discarded), then `start()`.
#[derive(Debug, Clone)]
pub struct StackBuilder {
    policy: String,
    gcs_links: usize,
    sim_args: Vec<String>,
    autopilot_args: Vec<String>,
    log: Option<PathBuf>,
    trace_decisions: bool,
}

impl StackBuilder {
    /// GCS links (udpout to free ports), default 1.
    pub fn links(mut self, gcs_links: usize) -> Self {
        self.gcs_links = gcs_links;
        self
    }

    /// Arguments added to vehicle-sim's command line.
    pub fn sim_args(mut self, args: &[&str]) -> Self {
        self.sim_args = args.iter().map(|a| (*a).to_owned()).collect();
        self
    }

    /// Arguments added to the autopilot's command line.
    pub fn autopilot_args(mut self, args: &[&str]) -> Self {
        self.autopilot_args = args.iter().map(|a| (*a).to_owned()).collect();
        self
    }

    /// Writes the autopilot's log (stderr) to `path`.
    pub fn log(mut self, path: &Path) -> Self {
        self.log = Some(path.to_path_buf());
        self
    }

    /// Adds every decision to the log (`autopilot::decisions` at trace level: the state, the
    /// target and the thrusts, exactly), for [`first_difference`].
    pub fn trace_decisions(mut self) -> Self {
        self.trace_decisions = true;
        self
    }

    pub fn start(self) -> Stack {
        let sim_args: Vec<&str> = self.sim_args.iter().map(String::as_str).collect();
        let (sim, sim_port) = start_sim(&sim_args);
        let gcs_ports: Vec<u16> = (0..self.gcs_links).map(|_| free_udp_port()).collect();
        let mut autopilot = Command::new(bin("autopilot"));
        autopilot.args([
            "--sim",
            &format!("udpout:127.0.0.1:{sim_port}"),
            "--policy",
            &self.policy,
        ]);
        for port in &gcs_ports {
            autopilot.args(["--gcs", &format!("udpout:127.0.0.1:{port}")]);
        }
        let state = temp_dir("state");
        if !self.autopilot_args.iter().any(|a| a == "--state-dir") {
            autopilot.args(state_dir_args(&state));
        }
        autopilot.args(&self.autopilot_args);
        if self.trace_decisions {
            autopilot.env("RUST_LOG", "info,autopilot::decisions=trace");
        }
        let stderr = match &self.log {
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
            _state: state,
        }
    }
}

impl Stack {
    /// A stack flying `policy` (`heuristic` or a policy file).
    pub fn builder(policy: &str) -> StackBuilder {
        StackBuilder {
            policy: policy.to_owned(),
            gcs_links: 1,
            sim_args: Vec::new(),
            autopilot_args: Vec::new(),
            log: None,
            trace_decisions: false,
        }
    }

    /// [`Stack::builder`] with `gcs_links` links and nothing else changed.
    pub fn start(policy: &str, gcs_links: usize) -> Stack {
        Self::builder(policy).links(gcs_links).start()
    }

    /// Flies `points` (north, up) as a mission with upload_mission.py on link 0, to completion
    /// within 60 s of wall time; asserts it completed and returns what the script printed.
    pub fn fly_mission(&self, dir: &Path, points: &[(f64, f64)]) -> String {
        let csv = waypoints_csv(dir, "mission.csv", points);
        let out = self.upload(0, &csv, &["--timeout", "60"], Duration::from_secs(90));
        assert!(out.status.success(), "{}", describe(&out));
        stdout(&out)
    }

    /// Runs upload_mission.py on `csv` against link `link` with `extra` arguments.
    pub fn upload(&self, link: usize, csv: &Path, extra: &[&str], timeout: Duration) -> Output {
        upload(&self.connect(link), csv, extra, timeout)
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

/// The arguments of upload_mission.py for `csv` on `connect`, then `extra`.
pub fn upload_args<'a>(connect: &'a str, csv: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![csv.to_str().expect("a UTF-8 path"), "--connect", connect];
    args.extend_from_slice(extra);
    args
}

/// Runs upload_mission.py on `csv` against `connect` (a pymavlink connection string) with
/// `extra` arguments, to completion or `timeout`.
pub fn upload(connect: &str, csv: &Path, extra: &[&str], timeout: Duration) -> Output {
    script(
        "upload_mission.py",
        &upload_args(connect, csv, extra),
        timeout,
    )
}

/// Target set `seed` of `count` targets, made by the real `trainer targets --seed S --count N`
/// (the benchmark's sets), as a CSV in `dir`.
pub fn target_set(dir: &Path, seed: u64, count: usize) -> PathBuf {
    let path = dir.join(format!("targets-{seed}.csv"));
    let made = Command::new(bin("trainer"))
        .args([
            "targets",
            "--seed",
            &seed.to_string(),
            "--count",
            &count.to_string(),
        ])
        .arg("--out")
        .arg(&path)
        .output()
        .expect("run trainer targets");
    assert!(made.status.success(), "{}", describe(&made));
    path
}

/// `trainer eval --policy P --targets T --json`: the benchmark's report of `policy` on the set.
pub fn trainer_eval(policy: &str, targets: &Path) -> serde_json::Value {
    trainer_eval_with(policy, targets, &[])
}

/// [`trainer_eval`] with `extra` arguments.
pub fn trainer_eval_with(policy: &str, targets: &Path, extra: &[&str]) -> serde_json::Value {
    let out = Command::new(bin("trainer"))
        .args(["eval", "--policy", policy, "--json", "--targets"])
        .arg(targets)
        .args(extra)
        .output()
        .expect("run trainer eval");
    assert!(out.status.success(), "{}", describe(&out));
    serde_json::from_slice(&out.stdout).expect("trainer eval --json prints JSON")
}

/// Runs one of the tests' own scripts (`tests/scripts/NAME`) to completion (or `timeout`).
pub fn test_script(name: &str, args: &[&str], timeout: Duration) -> Output {
    let child = Command::new(python())
        .arg(repo().join("tests").join("scripts").join(name))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start python");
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

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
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
    window_hits_of(text, 120)
}

/// The count of the `window SECS.00s: N reached` line of `--sim-seconds SECS`.
pub fn window_hits_of(text: &str, secs: u32) -> u64 {
    let prefix = format!("window {secs}.00s: ");
    text.lines()
        .find_map(|l| l.strip_prefix(prefix.as_str()))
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

/// The next datagram on `socket` (one made by [`local_socket`]), waiting up to 10 s however
/// loaded the machine: its length in `buffer` and its sender.
pub fn receive_any(socket: &UdpSocket, buffer: &mut [u8]) -> (usize, std::net::SocketAddr) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Ok(received) = socket.recv_from(buffer) {
            return received;
        }
        assert!(
            Instant::now() < deadline,
            "nothing arrived on {:?} within 10 s",
            socket.local_addr()
        );
    }
}

/// Flies `targets` (a CSV) with upload_mission.py for a window of `sim_secs` of sim time and
/// returns the script's output (see [`window_hits`]).
pub fn fly_window(stack: &Stack, targets: &Path, sim_secs: u32) -> Output {
    stack.upload(
        0,
        targets,
        &["--sim-seconds", &sim_secs.to_string(), "--timeout", "200"],
        Duration::from_secs(240),
    )
}

/// Writes the seed's heuristic as a policy file at `path` (a watched file to swap others onto).
pub fn write_heuristic_policy(path: &Path) {
    std::fs::write(
        path,
        r#"{"kind": "heuristic", "format_version": 1, "gains": {"ky": 1.0, "kx": 0.5, "abs_pitch_delta": 0.1, "abs_thrust_delta": 0.3}}"#,
    )
    .expect("write the heuristic policy file");
}

/// A minimal GCS in Rust (the workspace's own codec) for protocol-level checks.
#[derive(Debug)]
pub struct GcsClient {
    pub socket: UdpSocket,
    pub autopilot: Option<std::net::SocketAddr>,
    pub stats: sitl_link::DecodeStats,
    sequence: u8,
    /// The system commands and missions are addressed to (default 1).
    target_system: u8,
    /// With several vehicles on one socket: where each system was heard, and the one whose
    /// frames `wait_for` looks at (others are skipped).
    systems: std::collections::BTreeMap<u8, std::net::SocketAddr>,
    only_system: Option<u8>,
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
            target_system: 1,
            systems: Default::default(),
            only_system: None,
        }
    }

    /// Talks first, to `peer` (udpout semantics), from a free port.
    pub fn talk_to(peer: std::net::SocketAddr) -> GcsClient {
        let mut client = Self::listen(0);
        client.autopilot = Some(peer);
        client
    }

    pub fn send(&mut self, message: &sitl_link::MavMessage) {
        let bytes = self.encode(message);
        self.send_raw(&bytes);
    }

    pub fn encode(&mut self, message: &sitl_link::MavMessage) -> Vec<u8> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mavlink::MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: self.sequence,
        };
        sitl_link::encode(mavlink::MavlinkVersion::V2, header, message)
    }

    /// `message` as the next frame of this GCS, signed by `signer` at the current time.
    pub fn encode_signed(
        &mut self,
        signer: &mut sitl_link::signing::Signer,
        message: &sitl_link::MavMessage,
    ) -> Vec<u8> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mavlink::MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: self.sequence,
        };
        let unix_secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .expect("the clock is after 1970")
            .as_secs_f64();
        signer.encode(
            header,
            message,
            sitl_link::signing::timestamp_from_unix_secs(unix_secs),
        )
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        let to = self
            .autopilot
            .expect("heard from the autopilot first (wait_for)");
        self.socket.send_to(bytes, to).expect("send");
    }

    /// Talks to system `system_id` from now on (several vehicles on one GCS socket): sends go
    /// to where it was heard, `wait_for` sees only its frames. Waits until it is heard.
    pub fn select(&mut self, system_id: u8, timeout: Duration) {
        self.only_system = None;
        let deadline = Instant::now() + timeout;
        while !self.systems.contains_key(&system_id) {
            assert!(
                Instant::now() < deadline,
                "system {system_id} not heard within {timeout:?}"
            );
            self.wait_for(Duration::from_millis(200), |_| None::<()>);
        }
        self.autopilot = self.systems.get(&system_id).copied();
        self.target_system = system_id;
        self.only_system = Some(system_id);
    }

    /// Listens to every system again (after [`GcsClient::select`]).
    pub fn select_all(&mut self) {
        self.only_system = None;
    }

    /// Like [`GcsClient::wait_for`] over every system, with the system id that matched.
    pub fn wait_for_from<T>(
        &mut self,
        timeout: Duration,
        pick: impl FnMut(&sitl_link::MavMessage) -> Option<T>,
    ) -> Option<(u8, T)> {
        self.wait_matching(timeout, None, pick)
    }

    fn wait_matching<T>(
        &mut self,
        timeout: Duration,
        only: Option<u8>,
        mut pick: impl FnMut(&sitl_link::MavMessage) -> Option<T>,
    ) -> Option<(u8, T)> {
        let deadline = Instant::now() + timeout;
        let mut buffer = [0u8; 2048];
        while Instant::now() < deadline {
            let Ok((n, from)) = self.socket.recv_from(&mut buffer) else {
                continue;
            };
            for frame in sitl_link::decode_datagram(&buffer[..n], &mut self.stats) {
                let system = frame.header.system_id as u8;
                self.systems.insert(system, from);
                if only.is_some_and(|only| only != system) {
                    continue;
                }
                self.autopilot = Some(from);
                if let Some(found) = pick(&frame.message) {
                    return Some((system, found));
                }
            }
        }
        None
    }

    /// Uploads NAV_WAYPOINTs at (north, up) in LOCAL_NED and answers the autopilot's requests
    /// until its MISSION_ACK, whose result is returned (within `timeout` per answer).
    pub fn upload_mission(
        &mut self,
        points: &[(f64, f64)],
        timeout: Duration,
    ) -> mavlink::dialects::common::MavMissionResult {
        let items: Vec<_> = points
            .iter()
            .map(|&(north_m, up_m)| waypoint_item(north_m, up_m))
            .collect();
        self.upload_items(&items, items.len() as u16, timeout)
    }

    /// Announces `count` items, answers each request with that item of `items` (its `seq` and
    /// target set here) until the MISSION_ACK, and returns its result.
    pub fn upload_items(
        &mut self,
        items: &[mavlink::dialects::common::MISSION_ITEM_INT_DATA],
        count: u16,
        timeout: Duration,
    ) -> mavlink::dialects::common::MavMissionResult {
        use mavlink::dialects::common::{MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA};
        use sitl_link::MavMessage;
        let target_system = self.target_system;
        self.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system,
            target_component: 1,
            ..Default::default()
        }));
        loop {
            let next = self
                .wait_for(timeout, |m| match m {
                    MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
                    MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
                    _ => None,
                })
                .expect("the upload is answered");
            match next {
                Ok(seq) => self.send(&MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                    seq,
                    target_system,
                    target_component: 1,
                    ..items[usize::from(seq)].clone()
                })),
                Err(result) => return result,
            }
        }
    }

    /// Downloads the mission (MISSION_REQUEST_LIST, then MISSION_REQUEST_INT per item).
    pub fn download_mission(
        &mut self,
        timeout: Duration,
    ) -> Vec<mavlink::dialects::common::MISSION_ITEM_INT_DATA> {
        use mavlink::dialects::common::{MISSION_REQUEST_INT_DATA, MavMissionType};
        use sitl_link::MavMessage;
        let count = self.mission_count(timeout);
        (0..count)
            .map(|seq| {
                self.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                    seq,
                    target_system: self.target_system,
                    target_component: 1,
                    mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
                }));
                self.wait_for(timeout, |m| match m {
                    MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
                    _ => None,
                })
                .unwrap_or_else(|| panic!("item {seq} not sent within {timeout:?}"))
            })
            .collect()
    }

    /// MISSION_REQUEST_LIST of the mission: the MISSION_COUNT answered.
    pub fn mission_count(&mut self, timeout: Duration) -> u16 {
        use mavlink::dialects::common::{MISSION_REQUEST_LIST_DATA, MavMissionType};
        use sitl_link::MavMessage;
        self.send(&MavMessage::MISSION_REQUEST_LIST(
            MISSION_REQUEST_LIST_DATA {
                target_system: self.target_system,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            },
        ));
        self.wait_for(timeout, |m| match m {
            MavMessage::MISSION_COUNT(c) => Some(c.count),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no MISSION_COUNT within {timeout:?}"))
    }

    /// Sends COMMAND_LONG `command` with `params` and returns its COMMAND_ACK result.
    pub fn command(
        &mut self,
        command: mavlink::dialects::common::MavCmd,
        params: [f32; 7],
        timeout: Duration,
    ) -> mavlink::dialects::common::MavResult {
        use sitl_link::MavMessage;
        let [param1, param2, param3, param4, param5, param6, param7] = params;
        self.send(&MavMessage::COMMAND_LONG(
            mavlink::dialects::common::COMMAND_LONG_DATA {
                command,
                param1,
                param2,
                param3,
                param4,
                param5,
                param6,
                param7,
                target_system: self.target_system,
                target_component: 1,
                confirmation: 0,
            },
        ));
        self.wait_for(timeout, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no COMMAND_ACK for {command:?} within {timeout:?}"))
    }

    /// The text of the first STATUSTEXT starting with `prefix`, within `timeout`.
    /// A text sent in MAVLink 2 chunks (a shared non-zero id, 50 bytes each but the last) is
    /// returned whole.
    /// The seq of the next MISSION_ITEM_REACHED.
    pub fn reached(&mut self, timeout: Duration) -> u16 {
        self.wait_for(timeout, |m| match m {
            sitl_link::MavMessage::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        })
        .expect("a waypoint reached")
    }

    pub fn statustext_starting(&mut self, prefix: &str, timeout: Duration) -> String {
        const CHUNK_BYTES: usize = 50;
        let (mut text, id) = self
            .wait_for(timeout, |m| match m {
                sitl_link::MavMessage::STATUSTEXT(s) => {
                    let text = s.text.to_str().unwrap_or("").to_owned();
                    text.starts_with(prefix).then_some((text, s.id))
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("no STATUSTEXT starting {prefix:?} within {timeout:?}"));
        let mut last_len = text.len();
        while id != 0 && last_len == CHUNK_BYTES {
            let chunk = self
                .wait_for(timeout, |m| match m {
                    sitl_link::MavMessage::STATUSTEXT(s) if s.id == id => {
                        Some(s.text.to_str().unwrap_or("").to_owned())
                    }
                    _ => None,
                })
                .unwrap_or_else(|| panic!("the rest of {text:?} within {timeout:?}"));
            last_len = chunk.len();
            text.push_str(&chunk);
        }
        text
    }

    /// The first message for which `pick` returns Some, within `timeout` (from the selected
    /// system only, after [`GcsClient::select`]).
    pub fn wait_for<T>(
        &mut self,
        timeout: Duration,
        pick: impl FnMut(&sitl_link::MavMessage) -> Option<T>,
    ) -> Option<T> {
        let only = self.only_system;
        self.wait_matching(timeout, only, pick)
            .map(|(_, found)| found)
    }
}

/// A NAV_WAYPOINT at (north, up) in LOCAL_NED, autocontinue on.
pub fn waypoint_item(north_m: f64, up_m: f64) -> mavlink::dialects::common::MISSION_ITEM_INT_DATA {
    use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavCmd, MavFrame};
    MISSION_ITEM_INT_DATA {
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        frame: MavFrame::MAV_FRAME_LOCAL_NED,
        x: sitl_link::frames::int::local_e4(north_m),
        z: -up_m as f32,
        autocontinue: 1,
        ..Default::default()
    }
}

/// A TCP port on 127.0.0.1 for a server that starts later (see [`free_udp_port`]).
pub fn free_tcp_port() -> u16 {
    handed_out_port(|port| std::net::TcpListener::bind(("127.0.0.1", port)).is_ok())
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

/// SIGINT (as Ctrl-C) to the process group `child` leads (spawned with `process_group(0)`)
/// and wait for it to exit. The group, as a terminal's Ctrl-C, so a launcher (the
/// rerun-sdk's Python `rerun` script) and the program under it both hear it. A child that
/// inherited SIGINT ignored (from a shell without job control) must reset it first: see
/// tests/tests/recording.rs.
pub fn interrupt_and_wait(child: &mut Child) {
    let pid = child.id().to_string();
    let _ = Command::new("kill")
        .args(["-INT", "--", &format!("-{pid}")])
        .status();
    let deadline = Instant::now() + Duration::from_secs(10);
    while child.try_wait().ok().flatten().is_none() {
        assert!(
            Instant::now() < deadline,
            "process group {pid} still running 10 s after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A fake autopilot on the sim link: talks to vehicle-sim as the autopilot does (system 1,
/// component 1), for tests of the simulator alone.
#[derive(Debug)]
pub struct SimClient {
    pub socket: UdpSocket,
    sim: std::net::SocketAddr,
    sender: sitl_link::Sender,
    pub stats: sitl_link::DecodeStats,
}

impl SimClient {
    /// A client of the vehicle-sim listening on 127.0.0.1:`sim_port`, from a free port.
    pub fn new(sim_port: u16) -> SimClient {
        SimClient {
            socket: local_socket(0),
            sim: std::net::SocketAddr::from(([127, 0, 0, 1], sim_port)),
            sender: sitl_link::Sender::new(1, 1, None),
            stats: Default::default(),
        }
    }

    /// One frame of `message` from us.
    pub fn encode(&mut self, message: &sitl_link::MavMessage) -> Vec<u8> {
        self.sender.encode(message, 0.0)
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        self.socket
            .send_to(bytes, self.sim)
            .expect("send to vehicle-sim");
    }

    /// The actuator message for the state at `time_usec`.
    pub fn actuators(time_usec: u64, thrusts: vehicle_sim::Thrusts) -> sitl_link::MavMessage {
        sitl_link::actuator_message(time_usec, [thrusts.left, thrusts.right])
    }

    /// Sends `bytes` and returns the first state that comes back (time, state), within 5 s.
    pub fn exchange_raw(&mut self, bytes: &[u8]) -> (u64, vehicle_sim::State) {
        self.send_raw(bytes);
        let mut buffer = [0u8; 2048];
        for _ in 0..25 {
            let Ok((n, _)) = self.socket.recv_from(&mut buffer) else {
                continue;
            };
            for frame in sitl_link::decode_datagram(&buffer[..n], &mut self.stats) {
                if let Some((time_usec, values)) = sitl_link::parse_state(&frame.message) {
                    return (time_usec, vehicle_sim::State::from_array(values));
                }
            }
        }
        panic!("no state from vehicle-sim");
    }

    /// Sends `message` and returns the first state that comes back.
    pub fn exchange(&mut self, message: &sitl_link::MavMessage) -> (u64, vehicle_sim::State) {
        let bytes = self.encode(message);
        self.exchange_raw(&bytes)
    }
}

/// Generated set `seed` with every coordinate at what a LOCAL_NED mission item carries, so
/// `trainer eval` chases exactly the waypoints the autopilot flies: north in whole 0.1 mm (the
/// item's int32 `x`), up as an `f32` (its `z` is a float: 0.2193 flies as 0.21930000185966492).
/// Within 2e-9 m of the set, and a sampling planner still turns that into another plan
/// seconds later (it once moved the guided expert's 9th hit two steps). The same file as
/// `download_mission.py --csv` writes once the set is uploaded (tests/tests/scripts.rs).
pub fn mission_exact_set(dir: &Path, seed: u64, count: usize) -> PathBuf {
    use sitl_link::frames::int;
    let generated = target_set(dir, seed, count);
    let text = std::fs::read_to_string(&generated).expect("read the target set");
    let mut exact = String::from("x,y\n");
    for line in text.lines().skip(1) {
        let (x, y) = line.split_once(',').expect("x,y");
        let coordinate = |v: &str| -> f64 { v.parse().expect("a coordinate") };
        let north_m = int::local_from_e4(int::local_e4(coordinate(x)));
        // Rounded as the upload script's `z = -up` is (to nearest, so the sign does not matter).
        let up_m = f64::from(coordinate(y) as f32);
        exact.push_str(&format!("{north_m},{up_m}\n"));
    }
    let path = dir.join(format!("targets-{seed}-mission.csv"));
    std::fs::write(&path, exact).expect("write the target set");
    path
}

/// The sim step of each `reached seq=N t=SECS` line of upload_mission.py.
fn reached_steps(text: &str) -> Vec<u64> {
    text.lines()
        .filter(|l| l.starts_with("reached"))
        .map(|l| {
            let t = l.split_whitespace().nth(2).expect("reached seq=N t=SECS");
            let secs: f64 = t
                .trim_start_matches("t=")
                .trim_end_matches('s')
                .parse()
                .expect("t=SECS");
            (secs * 100.0).round() as u64
        })
        .collect()
}

/// The autopilot log's `mission flown from sim time T us, state: --start-state S` line: T and
/// S.
pub fn mission_start(log: &str) -> (u64, String) {
    let line = log
        .lines()
        .find(|l| l.contains("mission flown from sim time "))
        .unwrap_or_else(|| panic!("no mission start in the autopilot's log:\n{log}"));
    let usec = line
        .split("mission flown from sim time ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no sim time in {line:?}"));
    let state = line
        .split("--start-state ")
        .nth(1)
        .unwrap_or_else(|| panic!("no state in {line:?}"))
        .trim()
        .to_owned();
    (usec, state)
}

/// Flies `policy` on generated set `seed` through SITL (lockstep), then replays the mission
/// with `trainer eval --start-state`, from the state the autopilot logged as the mission's
/// first; returns the hit steps of each as `trainer eval` counts them (0-based from the
/// mission's first step, within its first `secs`), and the upload script's output.
pub fn sitl_and_eval_hits(policy: &str, seed: u64, secs: u32) -> (Vec<u64>, Vec<u64>, String) {
    let dir = temp_dir(&format!("parity-{seed}"));
    let targets = mission_exact_set(&dir, seed, 200);
    // A second more than the time compared: the script's window opens at the start's ACK,
    // which may come a few steps before the mission's first.
    let window_secs = secs + 1;
    let window = window_secs.to_string();
    let (sitl, offline, text) = sitl_and_replay(
        policy,
        &dir,
        &targets,
        &["--sim-seconds", &window],
        &["--duration-secs", &secs.to_string()],
    );
    assert_eq!(
        window_hits_of(&text, window_secs),
        reached_steps(&text).len() as u64,
        "{policy}: reached lines\n{text}"
    );
    (sitl, offline, text)
}

/// The mission `targets` flown by `policy` through SITL (lockstep) with upload_mission.py's
/// `upload_extra`, and replayed by `trainer eval --start-state` with `eval_extra`: each one's
/// hit steps, as `trainer eval` counts them (0-based from the mission's first step; SITL's
/// within the replay's length), and the upload script's output.
fn sitl_and_replay(
    policy: &str,
    dir: &Path,
    targets: &Path,
    upload_extra: &[&str],
    eval_extra: &[&str],
) -> (Vec<u64>, Vec<u64>, String) {
    let log = dir.join("autopilot.log");
    let mut stack = Stack::builder(policy).log(&log).trace_decisions().start();
    let mut text = upload_exact(&stack, targets, upload_extra);
    // Stopped cleanly, so its log ends with its report (states overtaken, retries): what a
    // failed comparison is read with.
    stack.stop_autopilot();
    let (sitl_steps, offline_steps) = replay_mission(policy, &log, targets, &text, eval_extra);
    let log_text = std::fs::read_to_string(&log).expect("read the autopilot's log");
    if sitl_steps != offline_steps {
        let replay = std::fs::read_to_string(decisions_csv(&log)).expect("read the replay's CSV");
        text.push_str(&first_difference(&log_text, &replay));
    }
    text.push_str("autopilot log (its decisions left out):\n");
    for line in log_text.lines().filter(|l| !l.contains(DECISIONS_TARGET)) {
        text.push_str(line);
        text.push('\n');
    }
    (sitl_steps, offline_steps, text)
}

/// Uploads and flies the mission `targets` on link 0 of `stack` with upload_mission.py's
/// `upload_extra`, at the autopilot's own acceptance radius; the script's output.
pub fn upload_exact(stack: &Stack, targets: &Path, upload_extra: &[&str]) -> String {
    // Radius 0: the autopilot's own (0.1 m as an f64, the hit radius of `trainer eval`), not
    // param2's f32 of 0.1.
    let mut upload = vec!["--timeout", "200", "--radius", "0"];
    upload.extend_from_slice(upload_extra);
    let out = stack.upload(0, targets, &upload, Duration::from_secs(240));
    assert!(out.status.success(), "{}", describe(&out));
    stdout(&out)
}

/// The mission flown by `policy` (the upload script's output `text`, the autopilot's `log`)
/// replayed by `trainer eval --start-state` with `eval_extra`: the hit steps of each, as
/// `trainer eval` counts them (0-based from the mission's first step; SITL's within the
/// replay's length).
pub fn replay_mission(
    policy: &str,
    log: &Path,
    targets: &Path,
    text: &str,
    eval_extra: &[&str],
) -> (Vec<u64>, Vec<u64>) {
    let log_text = std::fs::read_to_string(log).expect("read the autopilot's log");
    let (start_usec, start_state) = mission_start(&log_text);
    let csv = decisions_csv(log);
    let mut eval = vec![
        "--start-state",
        &start_state,
        "--decisions-csv",
        csv.to_str().expect("UTF-8 path"),
    ];
    eval.extend_from_slice(eval_extra);
    let offline = trainer_eval_with(policy, targets, &eval);
    let steps = offline["steps"].as_u64().expect("steps");
    let offline_steps: Vec<u64> = offline["hit_steps"]
        .as_array()
        .expect("hit_steps")
        .iter()
        .map(|s| s.as_u64().expect("a step"))
        .collect();
    // The policy acts on the state at the start's step; a hit is seen in the state after a
    // step, which `trainer eval` numbers from 0.
    let first = start_usec / 10_000 + 1;
    let sitl_steps = reached_steps(text)
        .into_iter()
        .map(|step| {
            step.checked_sub(first)
                .unwrap_or_else(|| panic!("{policy}: a hit before the mission's start\n{text}"))
        })
        .filter(|&step| step < steps)
        .collect();
    (sitl_steps, offline_steps)
}

/// Where [`replay_mission`] has the replay write its decisions: beside the autopilot's log.
fn decisions_csv(log: &Path) -> PathBuf {
    log.with_file_name("replay-decisions.csv")
}

/// The tracing target of the autopilot's decision lines.
const DECISIONS_TARGET: &str = "autopilot::decisions: ";

/// The first decision at which a SITL flight (`log`, an autopilot log with
/// [`StackBuilder::trace_decisions`]) and its replay (`replay`, `trainer eval --decisions-csv`)
/// part, as text naming the columns that differ: a state that differs after equal decisions
/// means the sim flew something else, equal states with other thrusts that the policy decided
/// otherwise, another target that the mission moved on differently.
pub fn first_difference(log: &str, replay: &str) -> String {
    let (start_usec, _) = mission_start(log);
    let sitl: std::collections::BTreeMap<u64, &str> = log
        .lines()
        .filter_map(|l| l.split(DECISIONS_TARGET).nth(1)?.trim().split_once(','))
        .filter_map(|(time, rest)| Some((time.parse().ok()?, rest)))
        .collect();
    let columns = policy::observation::DECISION_COLUMNS;
    for line in replay.lines().skip(1) {
        let Some((step, offline)) = line.split_once(',') else {
            continue;
        };
        let step: u64 = step.parse().expect("a step number");
        let time_usec = start_usec + step * 10_000;
        let Some(&online) = sitl.get(&time_usec) else {
            return format!(
                "first difference at mission step {step} (sim time {time_usec} us): the \
                 autopilot traced no decision (the state was not answered)\n  replay {offline}\n"
            );
        };
        if online != offline {
            let differ: Vec<&str> = columns
                .iter()
                .zip(online.split(',').zip(offline.split(',')))
                .filter(|(_, (a, b))| a != b)
                .map(|(name, _)| *name)
                .collect();
            return format!(
                "first difference at mission step {step} (sim time {time_usec} us) in {}\n  \
                 columns {}\n  SITL   {online}\n  replay {offline}\n",
                differ.join(", "),
                columns.join(",")
            );
        }
    }
    "every decision the replay made, the autopilot made alike\n".to_owned()
}

/// Parity to a short mission's end: the first `count` targets of generated set `seed` flown
/// through SITL until the mission completes, and replayed by `trainer eval --start-state
/// --hold-at-last` (the autopilot holds at the last waypoint and feeds it as the end of the
/// look-ahead): every hit at the same step, the last one included. Returns the hits.
pub fn assert_sitl_parity_to_the_end(policy: &str, seed: u64, count: usize) -> usize {
    let dir = temp_dir(&format!("parity-end-{seed}"));
    let targets = mission_exact_set(&dir, seed, count);
    let (sitl_steps, offline_steps, text) = sitl_and_replay(
        policy,
        &dir,
        &targets,
        &[],
        // Longer than any mission it is asked for: the replay holds after its last hit.
        &["--hold-at-last", "--duration-secs", "120"],
    );
    assert!(
        text.contains("complete t="),
        "{policy}: not completed\n{text}"
    );
    assert_eq!(
        sitl_steps.len(),
        count,
        "{policy}: every waypoint reached\n{text}"
    );
    assert_eq!(
        sitl_steps, offline_steps,
        "{policy} on the first {count} of set {seed}: hit steps through SITL vs trainer eval \
         --start-state --hold-at-last\n{text}"
    );
    eprintln!(
        "{policy} on the first {count} of set {seed}: all hit at the same step through SITL and \
         trainer eval --hold-at-last"
    );
    count
}

/// Parity of one policy on generated set `seed`: the mission flown through SITL (lockstep)
/// and replayed by `trainer eval` from the state the autopilot started it from hit the same
/// targets at the same steps, every one (see tests/tests/parity.rs), over the benchmark's 120 s.
/// Returns the hits.
pub fn assert_sitl_parity(policy: &str, seed: u64) -> usize {
    assert_sitl_parity_for(policy, seed, 120)
}

/// [`assert_sitl_parity`] over the first `secs` of the mission.
pub fn assert_sitl_parity_for(policy: &str, seed: u64, secs: u32) -> usize {
    let (sitl_steps, offline_steps, text) = sitl_and_eval_hits(policy, seed, secs);
    assert_eq!(
        sitl_steps, offline_steps,
        "{policy} on set {seed}: hit steps through SITL vs trainer eval --start-state\n{text}"
    );
    assert!(!offline_steps.is_empty(), "{policy} on set {seed}: no hits");
    eprintln!(
        "{policy} on set {seed}: {} hits in {secs} s, each at the same step through SITL and trainer eval",
        offline_steps.len()
    );
    offline_steps.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An autopilot log with a mission started at sim time 1 s and `decisions` traced from
    /// there (one per 10 ms step).
    fn log_with(decisions: &[&str]) -> String {
        let mut log = String::from(
            "INFO autopilot::service::autopilot: mission flown from sim time 1000000 us, \
             state: --start-state 0,0,0,0,0,0\n",
        );
        for (i, decision) in decisions.iter().enumerate() {
            let time_usec = 1_000_000 + i * 10_000;
            log.push_str(&format!("TRACE {DECISIONS_TARGET}{time_usec},{decision}\n"));
        }
        log
    }

    fn csv_with(decisions: &[&str]) -> String {
        let mut csv = format!("step,{}\n", policy::observation::DECISION_COLUMNS.join(","));
        for (i, decision) in decisions.iter().enumerate() {
            csv.push_str(&format!("{i},{decision}\n"));
        }
        csv
    }

    #[test]
    fn the_first_difference_names_its_step_and_columns() {
        let a = "0,0,0,0,0,0,0.3,0.2,0.5,0.5";
        let b = "0.001,0,0.1,0,0,0,0.3,0.2,0.6,0.4";
        let b_other_thrust = "0.001,0,0.1,0,0,0,0.3,0.2,0.6,0.41";
        let same = first_difference(&log_with(&[a, b]), &csv_with(&[a, b]));
        assert!(same.starts_with("every decision"), "{same}");
        let thrust = first_difference(&log_with(&[a, b]), &csv_with(&[a, b_other_thrust]));
        assert!(
            thrust.starts_with(
                "first difference at mission step 1 (sim time 1010000 us) in thrust_right\n"
            ),
            "{thrust}"
        );
        let missing = first_difference(&log_with(&[a]), &csv_with(&[a, b]));
        assert!(
            missing.contains("step 1") && missing.contains("no decision"),
            "{missing}"
        );
    }
}
