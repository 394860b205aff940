//! MAVProxy (pinned in tests/requirements.txt), driven as a user types: it connects, fetches
//! every parameter, sets one, lists the mission, clears the fence without touching the mission,
//! and never reports a fence breach.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use sitl_tests::*;

const WAIT: Duration = Duration::from_secs(30);

/// Lines MAVProxy printed, read on a thread so waits can time out.
struct Console {
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Console {
    /// The first line containing `pattern` from now on, within `WAIT`.
    fn expect(&mut self, pattern: &str) -> String {
        self.within(pattern, WAIT).unwrap_or_else(|| {
            panic!(
                "MAVProxy never printed {pattern:?}:\n{}",
                self.seen.join("\n")
            )
        })
    }

    /// The first line containing `pattern` within `timeout`, if any.
    fn within(&mut self, pattern: &str, timeout: Duration) -> Option<String> {
        let deadline = Instant::now() + timeout;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if line.contains(pattern) {
                        return Some(line);
                    }
                }
                Err(_) => break,
            }
        }
        None
    }
}

#[test]
fn mavproxy_fetches_parameters_sets_one_lists_the_mission_and_clears_the_fence_only() {
    let stack = Stack::start("heuristic", 1);
    let dir = temp_dir("mavproxy");
    let csv = waypoints_csv(&dir, "wp.csv", &[(0.2, 0.1), (-0.2, 0.1), (0.0, -0.2)]);
    let up = stack.upload(0, &csv, &["--no-start"], Duration::from_secs(60));
    assert!(up.status.success(), "{}", describe(&up));

    let mavproxy = python().parent().unwrap().join("mavproxy.py");
    // Killed when dropped, also when an expectation fails.
    let mut child = Guard(
        Command::new(python())
            .arg(mavproxy)
            .arg(format!("--master=udpin:127.0.0.1:{}", stack.gcs_ports[0]))
            .arg("--default-modules=param,wp,fence,cmdlong,mode")
            .current_dir(&dir) // its logs and parameter file go here
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start MAVProxy"),
    );
    let stdout = child.0.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut console = Console {
        lines: rx,
        seen: Vec::new(),
    };
    let mut stdin = child.0.stdin.take().unwrap();
    let mut say = |command: &str| {
        writeln!(stdin, "{command}").unwrap();
        stdin.flush().unwrap();
    };

    console.expect("Detected vehicle 1:1");
    let received = console.expect("Received");
    assert!(received.contains("Received 16 parameters"), "{received}");
    say("param set NAV_ACC_RAD 0.3");
    // `param show` prints MAVProxy's copy, updated when the vehicle's PARAM_VALUE arrives.
    let deadline = Instant::now() + WAIT;
    loop {
        say("param show NAV_ACC_RAD");
        let shown = console.expect("NAV_ACC_RAD ");
        if shown.contains("0.3000") {
            break;
        }
        assert!(Instant::now() < deadline, "never set: {shown}");
        console.within("never printed", Duration::from_millis(300));
    }
    say("wp list");
    console.expect("Requesting 3 waypoints");
    say("fence clear");
    console.expect("Got MISSION_ACK: TYPE_FENCE: ACCEPTED");
    say("wp list");
    console.expect("Requesting 3 waypoints");
    say("exit");
    drop(child);
    let all = console.seen.join("\n");
    assert!(!all.to_lowercase().contains("breach"), "{all}");
    // The vehicle holds the value MAVProxy set.
    let read = script(
        "params.py",
        &["--connect", &stack.connect(0), "NAV_ACC_RAD"],
        Duration::from_secs(30),
    );
    assert_eq!(
        stdout_of(&read).trim(),
        "NAV_ACC_RAD = 0.3",
        "{}",
        describe(&read)
    );
}

fn stdout_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}
