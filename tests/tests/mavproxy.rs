//! MAVProxy (pinned in tests/requirements.txt), driven as a user types: it connects, fetches
//! every parameter, sets one, lists the mission, clears the fence without touching the mission,
//! and never reports a fence breach; it loads a WPL file written as QGroundControl writes it
//! (the home as item 0 in frame 0), flies it to its end, and saves it back for our scripts.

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

/// MAVProxy on a GCS port, its console read on a thread; killed when dropped.
struct MavProxy {
    _child: Guard,
    stdin: std::process::ChildStdin,
    console: Console,
}

impl MavProxy {
    /// MAVProxy connected to `gcs_port`, its logs and saved files in `dir`.
    fn start(gcs_port: u16, dir: &std::path::Path) -> MavProxy {
        let mavproxy = python().parent().unwrap().join("mavproxy.py");
        let mut child = Guard(
            Command::new(python())
                .arg(mavproxy)
                .arg(format!("--master=udpin:127.0.0.1:{gcs_port}"))
                .arg("--default-modules=param,wp,fence,cmdlong,mode")
                .current_dir(dir) // its logs and parameter file go here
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
        let stdin = child.0.stdin.take().unwrap();
        MavProxy {
            _child: child,
            stdin,
            console: Console {
                lines: rx,
                seen: Vec::new(),
            },
        }
    }

    /// Types `command` and Enter.
    fn say(&mut self, command: &str) {
        writeln!(self.stdin, "{command}").unwrap();
        self.stdin.flush().unwrap();
    }
}

#[test]
fn mavproxy_fetches_parameters_sets_one_lists_the_mission_and_clears_the_fence_only() {
    let stack = Stack::start("heuristic", 1);
    let dir = temp_dir("mavproxy");
    let csv = waypoints_csv(&dir, "wp.csv", &[(0.2, 0.1), (-0.2, 0.1), (0.0, -0.2)]);
    let up = stack.upload(0, &csv, &["--no-start"], Duration::from_secs(60));
    assert!(up.status.success(), "{}", describe(&up));

    let mut proxy = MavProxy::start(stack.gcs_ports[0], &dir);
    let console = &mut proxy.console;
    let mut say = |command: &str| {
        writeln!(proxy.stdin, "{command}").unwrap();
        proxy.stdin.flush().unwrap();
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
    let all = console.seen.join("\n");
    drop(proxy);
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

/// gcs-scripts/demo_mission.waypoints is written as QGroundControl and Mission Planner write
/// WPL: item 0 the home in MAV_FRAME_GLOBAL (altitude above mean sea level), the waypoints in
/// frame 3. MAVProxy uploads it whole, item 0 included (PX4 flies that as a waypoint, and so
/// does the autopilot); the mission flies to its end; `wp save` writes it back, and our scripts
/// read that file as the same mission (its item 0 the home again), to the 6 decimals of a degree
/// MAVProxy writes.
#[test]
fn mavproxy_loads_a_wpl_file_with_its_home_in_frame_0_flies_it_and_saves_it_for_our_scripts() {
    use mavlink::dialects::common::{MavCmd, MissionState};
    use sitl_link::MavMessage;

    let dir = temp_dir("mavproxy-wpl");
    let stack = Stack::start(&shipped_policy("distilled"), 2);
    let wpl = repo().join("gcs-scripts/demo_mission.waypoints");
    let lines = std::fs::read_to_string(&wpl).unwrap();
    let items = lines.lines().skip(1).count();
    let mut watch = GcsClient::listen(stack.gcs_ports[1]);
    watch
        .wait_for(WAIT, |m| {
            matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
        })
        .expect("the autopilot's HEARTBEAT");

    let mut proxy = MavProxy::start(stack.gcs_ports[0], &dir);
    proxy.console.expect("Detected vehicle 1:1");
    proxy.say(&format!("wp load {}", wpl.display()));
    proxy.console.expect(&format!("Sent all {items} waypoints"));
    // Accepted whole: the vehicle counts every line, the home included. MAVProxy says "Sent
    // all" when the last item leaves it, before the vehicle has stored the mission: wait for
    // the vehicle's MISSION_CURRENT to carry it.
    watch
        .wait_for(WAIT, |m| {
            matches!(m, MavMessage::MISSION_CURRENT(c) if c.total == items as u16).then_some(())
        })
        .expect("MISSION_CURRENT with the whole mission");
    assert_eq!(watch.mission_count(WAIT), items as u16);
    proxy.say("long MISSION_START 0 0");
    let flight = Duration::from_secs(60);
    let mut reached = Vec::new();
    watch
        .wait_for(flight, |m| match m {
            MavMessage::MISSION_ITEM_REACHED(r) => {
                reached.push(r.seq);
                None
            }
            MavMessage::MISSION_CURRENT(c)
                if c.mission_state == MissionState::MISSION_STATE_COMPLETE
                    && usize::from(c.total) == items =>
            {
                Some(())
            }
            _ => None,
        })
        .unwrap_or_else(|| panic!("mission not complete within {flight:?}: reached {reached:?}"));
    let all: Vec<u16> = (0..items as u16).collect();
    assert_eq!(
        reached, all,
        "every item reached in order, item 0 (the home) first"
    );

    let saved = dir.join("saved.waypoints");
    // `wp save` downloads the vehicle's mission, then writes it.
    proxy.say(&format!("wp save {}", saved.display()));
    proxy
        .console
        .expect(&format!("Requesting {items} waypoints"));
    proxy.console.expect(&format!("Saved {items} waypoints to"));
    proxy.say("exit");
    drop(proxy);

    // Our scripts read the saved file as the same mission: item 0 the home, the rest the
    // waypoints, each on the plane where the original put it.
    let read = |path: &std::path::Path| {
        let code = "import sys; sys.path.insert(0, sys.argv[1]); import mission_files as m; \
                    f = m.read_mission(sys.argv[2]); \
                    print(f.home); [print(i.frame, i.command, m.encode_xy(i.frame, i.x), \
                    m.encode_xy(i.frame, i.y), i.z) for i in f.items]";
        let out = Command::new(python())
            .args(["-c", code])
            .arg(repo().join("gcs-scripts"))
            .arg(path)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", describe(&out));
        stdout_of(&out)
    };
    let (original, back) = (read(&wpl), read(&saved));
    let rows = |text: &str| -> Vec<Vec<f64>> {
        text.lines()
            .skip(1)
            .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let (original_rows, back_rows) = (rows(&original), rows(&back));
    assert_eq!(original_rows.len(), items - 1, "{original}");
    assert_eq!(back_rows.len(), original_rows.len(), "{back}");
    for (a, b) in original_rows.iter().zip(&back_rows) {
        assert_eq!((a[0], a[1]), (b[0], b[1]), "frame and command: {a:?} {b:?}");
        assert_eq!(a[1], f64::from(MavCmd::MAV_CMD_NAV_WAYPOINT as u16));
        // MAVProxy sends int(degrees x 1e7), truncating where we round (1 unit), and `wp save`
        // prints degrees to 6 decimals (5 units more): 6e-7 degrees, 7 cm.
        assert!((a[2] - b[2]).abs() <= 6.0 && a[3] == b[3], "{a:?} {b:?}");
        assert!((a[4] - b[4]).abs() < 1e-6, "altitude: {a:?} {b:?}");
    }
}
