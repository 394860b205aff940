//! A policy written in Python (`learning_to_fly.export_mlp`, the MLP form of a neural file)
//! flies in the autopilot: SITL parity with `trainer eval`, and a hot swap into a running
//! autopilot. Needs the package installed in the venv (scripts/test does it).

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::path::Path;
use std::time::Duration;

use sitl_tests::*;

const WAIT: Duration = Duration::from_secs(20);

/// The shipped network re-exported from Python as layers (weight[out][in] per layer), plus
/// `extra` arguments of export_network.py.
fn export_shipped_with(out: &Path, extra: &[&str]) {
    let shipped = shipped_policy("neural");
    let mut args = vec![shipped.as_str(), out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let made = test_script("export_network.py", &args, Duration::from_secs(60));
    assert!(made.status.success(), "{}", describe(&made));
    let text = std::fs::read_to_string(out).unwrap();
    assert!(text.contains("\"layers\""), "the MLP form: {text:.300}");
}

fn export_shipped(out: &Path) {
    export_shipped_with(out, &[]);
}

/// A continuous policy that reads the next target (the network plus `next_dx_m`, `next_dy_m`
/// inputs): SITL to the step as `trainer eval`, so the autopilot feeds the mission's next
/// waypoint exactly as `trainer eval` feeds the next target.
#[test]
fn the_look_ahead_is_fed_as_trainer_eval_feeds_it() {
    let dir = temp_dir("exported-next");
    let exported = dir.join("with-next.json");
    export_shipped_with(&exported, &["--with-next", "0.3"]);
    let text = std::fs::read_to_string(&exported).unwrap();
    assert!(text.contains("\"next_dx_m\""));
    let policy = exported.to_str().unwrap();
    // It does read the next target: without it (`--look-ahead 0`, next = current) it flies
    // another flight.
    let targets = target_set(&dir, 103, 200);
    let with = trainer_eval(policy, &targets);
    let out = std::process::Command::new(bin("trainer"))
        .args([
            "eval",
            "--policy",
            policy,
            "--json",
            "--look-ahead",
            "0",
            "--targets",
        ])
        .arg(&targets)
        .output()
        .unwrap();
    let without: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_ne!(with["hit_steps"], without["hit_steps"]);
    assert_sitl_parity(policy, 103);
}

#[test]
fn an_exported_mlp_flies_in_sitl_as_trainer_eval_reports() {
    let dir = temp_dir("exported");
    let exported = dir.join("exported.json");
    export_shipped(&exported);
    let hits = assert_sitl_parity(exported.to_str().unwrap(), 101);
    assert!(
        hits >= 40,
        "the re-exported network hits like the shipped one: {hits}"
    );
}

#[test]
fn an_exported_mlp_swaps_into_a_running_autopilot() {
    let dir = temp_dir("exported-swap");
    let watched = dir.join("policy.json");
    write_heuristic_policy(&watched);
    let stack = Stack::builder(watched.to_str().unwrap())
        .links(2)
        .sim_args(&["--realtime", "--speed", "2"])
        .start();
    let mut observer = GcsClient::listen(stack.gcs_ports[1]);
    let points: Vec<(f64, f64)> = (0..8)
        .map(|i| if i % 2 == 0 { (0.4, 0.2) } else { (-0.4, -0.2) })
        .collect();
    let csv = waypoints_csv(&dir, "mission.csv", &points);
    let flight = spawn_script(
        "upload_mission.py",
        &upload_args(&stack.connect(0), &csv, &["--timeout", "100"]),
    );
    observer.reached(WAIT);
    // export_mlp writes atomically (a temporary file renamed over the watched one).
    export_shipped(&watched);
    observer.statustext_starting("Policy now neural from policy.json", WAIT);
    let out = wait_with_timeout(flight, Duration::from_secs(120));
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    assert_eq!(reached_seqs(&text), (0..8).collect::<Vec<u32>>(), "{text}");
}
