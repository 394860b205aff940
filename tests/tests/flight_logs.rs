//! The autopilot's flight logs read by the tools people open them with: `--tlog` by pymavlink's
//! `mavlogdump.py` (both directions of the GCS link, with their wall-clock timestamps) and
//! `--ulog` by `pyulog` (PX4's topics with sim-time timestamps, the mission's end, the events),
//! each finished cleanly when the autopilot is stopped with SIGTERM.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::process::Command;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use sitl_tests::*;

fn unix_secs() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

#[test]
fn the_tlog_reads_in_mavlogdump_and_the_ulog_in_pyulog() {
    let dir = temp_dir("flight-logs");
    let (tlog, ulog) = (dir.join("flight.tlog"), dir.join("flight.ulg"));
    let started = unix_secs();
    let mut stack = Stack::builder(&shipped_policy("distilled"))
        .autopilot_args(&[
            "--tlog",
            tlog.to_str().unwrap(),
            "--ulog",
            ulog.to_str().unwrap(),
        ])
        .start();
    let points = [(0.2, 0.1), (-0.2, 0.1), (0.0, -0.2)];
    stack.fly_mission(&dir, &points);
    assert!(stack.stop_autopilot().success());
    let stopped = unix_secs();

    // mavlogdump.py as a user runs it; its JSON has NaN for NaN fields.
    let dump = Command::new(python())
        .arg(python().parent().unwrap().join("mavlogdump.py"))
        .args(["--format", "json", "--show-source"])
        .arg(&tlog)
        .output()
        .unwrap();
    assert!(dump.status.success(), "{}", describe(&dump));
    let messages: Vec<serde_json::Value> = stdout(&dump)
        .lines()
        .map(|l| serde_json::from_str(&l.replace("NaN", "null")).unwrap())
        .collect();
    let of = |kind: &str| -> Vec<&serde_json::Value> {
        messages
            .iter()
            .filter(|m| m["meta"]["type"] == kind)
            .collect()
    };
    let from = |m: &serde_json::Value| m["meta"]["srcSystem"].as_u64().unwrap();
    assert!(
        of("HEARTBEAT").iter().any(|m| from(m) == 1),
        "the autopilot's"
    );
    let counts = of("MISSION_COUNT");
    assert!(
        counts
            .iter()
            .any(|m| from(m) == 255 && m["data"]["count"] == 3),
        "the GCS's upload, received: {counts:?}"
    );
    let reached: Vec<u64> = of("MISSION_ITEM_REACHED")
        .iter()
        .map(|m| m["data"]["seq"].as_u64().unwrap())
        .collect();
    assert_eq!(reached, [0, 1, 2]);
    let stamps: Vec<f64> = messages
        .iter()
        .map(|m| m["meta"]["timestamp"].as_f64().unwrap())
        .collect();
    assert!(stamps.windows(2).all(|w| w[0] <= w[1]), "in time order");
    assert!(
        stamps[0] >= started - 1.0 && stamps[stamps.len() - 1] <= stopped + 1.0,
        "wall-clock stamps within the test: {} .. {} vs {started} .. {stopped}",
        stamps[0],
        stamps[stamps.len() - 1]
    );

    let out = test_script(
        "ulog_summary.py",
        &[ulog.to_str().unwrap()],
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "{}", describe(&out));
    let summary: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let topics = &summary["topics"];
    let steps = topics["vehicle_local_position"]["samples"]
        .as_u64()
        .unwrap();
    assert!(steps > 100, "a sample a step: {steps}");
    for topic in [
        "vehicle_local_position",
        "vehicle_attitude",
        "actuator_motors",
        "position_setpoint",
        "policy_decision",
    ] {
        assert_eq!(topics[topic]["samples"], steps, "{topic}");
        assert_eq!(topics[topic]["increasing"], true, "{topic}");
        let (first, last) = (
            topics[topic]["first_us"].as_u64().unwrap(),
            topics[topic]["last_us"].as_u64().unwrap(),
        );
        assert_eq!(last - first, (steps - 1) * 10_000, "{topic}: 10 ms steps");
    }
    // The mission ended at its last waypoint: PX4's NED x is North, z is down.
    let mission = &topics["mission_result"]["last"];
    assert_eq!(
        (
            &mission["finished"],
            &mission["seq_total"],
            &mission["seq_reached"]
        ),
        (
            &serde_json::json!(1),
            &serde_json::json!(3),
            &serde_json::json!(2)
        ),
        "{mission}"
    );
    let position = &topics["vehicle_local_position"]["last"];
    let (x, z) = (
        position["x"].as_f64().unwrap(),
        position["z"].as_f64().unwrap(),
    );
    assert!(
        (x - 0.0).abs() < 0.15 && (z - 0.2).abs() < 0.15,
        "{position}"
    );
    assert!(
        topics["actuator_motors"]["last"]["control[2]"].is_null(),
        "no third motor"
    );
    let logged: Vec<String> = summary["logged"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l[2].as_str().unwrap().to_owned())
        .collect();
    for seq in 0..3 {
        assert!(
            logged
                .iter()
                .any(|l| l == &format!("Reached waypoint {seq}")),
            "{logged:?}"
        );
    }
    assert_eq!(summary["info"]["sys_name"], "learning-to-fly autopilot");
}
