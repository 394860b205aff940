//! Swapping the autopilot's policy file while it flies (real time at 2x, so the swaps land
//! mid-mission): good files take over and are announced, bad ones are refused and change nothing.
//! Not faster: the shipped network survives 50 steps on one command in 125 of 134 stalled
//! flights and 100 steps in none (`cargo run --release -p trainer --example stall_tolerance`);
//! at 2x a 100 ms stall of a process on a loaded machine is 20 steps, at 20x it would be 200.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::path::Path;
use std::time::Duration;

use sitl_link::MavMessage;
use sitl_tests::*;

const WAIT: Duration = Duration::from_secs(20);

fn statustext_starting(client: &mut GcsClient, prefix: &str) -> String {
    client.statustext_starting(prefix, WAIT)
}

fn reached(client: &mut GcsClient) -> u16 {
    client.reached(WAIT)
}

fn long_mission(dir: &Path) -> std::path::PathBuf {
    let points: Vec<(f64, f64)> = (0..12)
        .map(|i| match i % 4 {
            0 => (0.4, 0.25),
            1 => (-0.4, 0.25),
            2 => (-0.4, -0.25),
            _ => (0.4, -0.25),
        })
        .collect();
    waypoints_csv(dir, "long.csv", &points)
}

#[test]
fn heuristic_then_qtable_then_neural_mid_mission_and_the_mission_completes() {
    let dir = temp_dir("swap");
    let watched = dir.join("policy.json");
    write_heuristic_policy(&watched);
    let stack = Stack::builder(watched.to_str().unwrap())
        .links(2)
        .sim_args(&["--realtime", "--speed", "2"])
        .start();
    let mut observer = GcsClient::listen(stack.gcs_ports[1]);
    let csv = long_mission(&dir);
    let flight = spawn_script(
        "upload_mission.py",
        &upload_args(&stack.connect(0), &csv, &["--timeout", "100"]),
    );
    reached(&mut observer);

    // An atomic rename over the watched file.
    let staged = dir.join("staged.json");
    std::fs::copy(shipped_policy("qtable"), &staged).unwrap();
    std::fs::rename(&staged, &watched).unwrap();
    statustext_starting(&mut observer, "Policy now qtable from policy.json");
    reached(&mut observer);

    // An in-place rewrite.
    std::fs::write(&watched, std::fs::read(shipped_policy("neural")).unwrap()).unwrap();
    statustext_starting(&mut observer, "Policy now neural from policy.json");

    let out = wait_with_timeout(flight, Duration::from_secs(120));
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    assert_eq!(reached_seqs(&text), (0..12).collect::<Vec<u32>>(), "{text}");
}

#[test]
fn broken_policy_files_are_refused_and_the_running_policy_stays() {
    let dir = temp_dir("broken");
    let watched = dir.join("policy.json");
    let good = std::fs::read_to_string(shipped_policy("neural")).unwrap();
    std::fs::write(&watched, &good).unwrap();
    let stack = Stack::builder(watched.to_str().unwrap())
        .links(2)
        .sim_args(&["--realtime", "--speed", "2"])
        .start();
    let mut observer = GcsClient::listen(stack.gcs_ports[1]);
    observer
        .wait_for(WAIT, |m| {
            matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
        })
        .unwrap();

    // The first parameter replaced by 1e39: valid JSON, but inf as an f32.
    let first = good.find("\"parameters\": [").unwrap();
    let start = good[first..].find('[').unwrap() + first + 1;
    let end = good[start..].find(',').unwrap() + start;
    let overflow = format!("{}\n    1e39{}", &good[..start], &good[end..]);
    // Each refused for its own reason, which the STATUSTEXT names.
    let broken = [
        (good[..good.len() / 2].to_owned(), "EOF"),
        (good.replacen("\"neural\"", "\"lookup\"", 1), "lookup"),
        (
            good.replacen("\"hidden\": 64", "\"hidden\": 63", 1),
            "parameters",
        ),
        (
            good.replacen("\"parameters\": [", "\"parameters\": [\n    NaN,", 1),
            "expected value",
        ),
        (overflow, "parameter 0 is not finite"),
    ];
    for (text, reason) in broken {
        std::fs::write(&watched, text).unwrap();
        let said = statustext_starting(&mut observer, "Policy file policy.json refused");
        assert!(said.contains(reason), "{reason:?} not in {said:?}");
    }

    // Nothing changed: the network still flies a mission to the end.
    let flown = stack.fly_mission(&dir, &[(0.3, 0.2), (-0.3, -0.2), (0.0, 0.0)]);
    assert_eq!(reached_seqs(&flown), vec![0, 1, 2]);
}
