//! vehicle-sim and the autopilot on free ports: [`Stack::builder`], then what differs.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::{
    Guard, TestDir, bin, describe, free_udp_port, state_dir_args, stdout, temp_dir, upload,
    waypoints_csv,
};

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
