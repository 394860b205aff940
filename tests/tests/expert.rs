//! The model-based expert (`kind: "expert"`) flies in the autopilot with look-ahead, hitting
//! about what `trainer eval` reports. Not to the step, unlike the networks: SITL starts the
//! mission from the hold at home, not from rest exactly at home, and a sampling planner is a
//! discontinuous function of its state, so millimetres at the start become another choice of
//! plan some seconds later. That the look-ahead reaches the policy exactly as `trainer eval`
//! feeds it is pinned by a continuous policy that reads it (tests/tests/python_export.rs). A
//! small planner keeps the debug build quick; the shipped ones differ only in their numbers.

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
    let (sitl, eval, text) = sitl_and_eval_hits(&small_expert(&dir, 3), 102);
    assert!(
        sitl.len().abs_diff(eval.len()) <= eval.len() / 10,
        "SITL {} hits, trainer eval {}\n{text}",
        sitl.len(),
        eval.len()
    );
    // The first hits, before the start's millimetres matter, come as offline: the same steps
    // apart (SITL's steps count from the sim's start, trainer eval's from the flight's).
    let apart = |steps: &[u64]| {
        steps
            .windows(2)
            .take(5)
            .map(|w| w[1] - w[0])
            .collect::<Vec<_>>()
    };
    let (sitl_apart, eval_apart) = (apart(&sitl), apart(&eval));
    assert!(
        sitl_apart[0].abs_diff(eval_apart[0]) <= 2,
        "{sitl_apart:?} vs {eval_apart:?}"
    );
    assert_eq!(sitl_apart[1..], eval_apart[1..], "the first hits");
    assert!(
        eval.len() >= 30,
        "even a small planner that sees ahead hits often: {}",
        eval.len()
    );
}
