//! The model-based expert (`kind: "expert"`) flies in the autopilot as `trainer eval` flies
//! it, hit for hit and step for step, with look-ahead: the mission replayed offline from the
//! state the autopilot started it from (`trainer eval --start-state`) is the SITL flight. A
//! sampling planner turns any difference in its input into another plan some seconds later,
//! so this pins that the autopilot feeds it exactly what `trainer eval` does (the state and
//! the commands cross the sim link bit for bit, the waypoints and the acceptance radius are
//! the set's). A small planner flies the whole 120 s; the shipped ones the first 30 s (each
//! plans thousands of rollouts per knot, slow in a debug build).

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use sitl_tests::*;

fn small_expert(dir: &std::path::Path, look_ahead: usize) -> String {
    let observation = policy::policy_file::ExpertFile::observation_names(look_ahead);
    let file = serde_json::json!({
        "kind": "expert",
        "format_version": 1,
        "observation": observation,
        "action": ["thrust_left", "thrust_right"],
        "planner": {"samples": 24, "iterations": 2, "elites": 4, "look_ahead": look_ahead},
    });
    let path = dir.join(format!("expert-{look_ahead}.json"));
    std::fs::write(&path, file.to_string()).unwrap();
    path.to_str().unwrap().to_owned()
}

#[test]
fn an_expert_with_look_ahead_flies_in_sitl_as_trainer_eval_reports() {
    let dir = temp_dir("expert");
    let hits = assert_sitl_parity(&small_expert(&dir, 3), 102);
    assert!(
        hits >= 30,
        "even a small planner that sees ahead hits often: {hits}"
    );
}

/// The end of a short mission: the autopilot holds at its last waypoint and feeds it as the
/// end of the look-ahead; `trainer eval --hold-at-last` does the same, so even the last hit
/// (planned with the hold point in view) comes at the same step.
#[test]
fn an_expert_flies_a_short_mission_to_its_end_as_trainer_eval_holding_at_the_last() {
    let dir = temp_dir("expert-end");
    assert_sitl_parity_to_the_end(&small_expert(&dir, 3), 101, 8);
}

#[test]
fn the_shipped_experts_fly_in_sitl_as_trainer_eval_reports() {
    for (name, seed) in [
        ("expert", 101),
        ("expert-next", 102),
        ("expert-current", 103),
        ("expert-current-guided", 102),
        // The ceiling estimate cannot keep up with real time (4x the rollouts), but in
        // lockstep it flies as offline like the others.
        ("expert-ceiling", 102),
    ] {
        let hits = assert_sitl_parity_for(&shipped_policy(name), seed, 30);
        assert!(hits >= 10, "{name}: {hits} hits in 30 s");
    }
}

/// Real time at 2x (a step every 5 ms of wall time, the sim holding the last command when an
/// answer is late), as the network flies in `python_export.rs`: each shipped expert plans within
/// the step and reaches every waypoint of a mission across the screen.
#[test]
fn the_shipped_experts_fly_a_mission_in_real_time_at_2x() {
    let dir = temp_dir("expert-realtime");
    let points: Vec<(f64, f64)> = (0..8)
        .map(|i| if i % 2 == 0 { (0.4, 0.2) } else { (-0.4, -0.2) })
        .collect();
    let csv = waypoints_csv(&dir, "mission.csv", &points);
    for name in [
        "expert",
        "expert-next",
        "expert-current",
        "expert-current-guided",
    ] {
        let stack = Stack::builder(&shipped_policy(name))
            .sim_args(&["--realtime", "--speed", "2"])
            .start();
        let out = stack.upload(
            0,
            &csv,
            &["--timeout", "100"],
            std::time::Duration::from_secs(120),
        );
        let text = stdout(&out);
        assert!(out.status.success(), "{name}: {}", describe(&out));
        assert_eq!(
            reached_seqs(&text),
            (0..8).collect::<Vec<u32>>(),
            "{name}: {text}"
        );
    }
}
