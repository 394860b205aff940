//! Parity: 120 s of a generated target set flown through SITL (lockstep) is the flight
//! `trainer eval` reports for the same policy and set: the same hits, each the same number of
//! steps after the one before.
//!
//! Exact, not within a tolerance, but for one argued step: both ends step the same model with
//! the same commands (the sim link carries each state as an f32 pair, ~1e-15 from the f64, see
//! tests/in_process.rs). What differs is the start: `trainer eval` starts at rest at home, SITL
//! where the hold before the mission left the drone (the heuristic holds home exactly, the
//! network hovers within millimetres of it). So the first hit may come a step or two apart
//! (and its time is read from telemetry, which may lag the start); from it on, every interval
//! between hits is the same to the step.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use sitl_tests::*;

/// Steps between consecutive hits.
fn intervals(steps: &[u64]) -> Vec<u64> {
    steps.windows(2).map(|w| w[1] - w[0]).collect()
}

/// The sim step of each `reached seq=N t=SECS` line of upload_mission.py.
fn reached_steps(text: &str) -> Vec<u64> {
    text.lines()
        .filter(|l| l.starts_with("reached"))
        .map(|l| {
            let t = l.split_whitespace().nth(2).unwrap();
            let secs: f64 = t
                .trim_start_matches("t=")
                .trim_end_matches('s')
                .parse()
                .unwrap();
            (secs * 100.0).round() as u64
        })
        .collect()
}

fn check(policy: &str, seed: &str) {
    let dir = temp_dir(&format!("parity-{seed}"));
    let targets = target_set(&dir, seed.parse().unwrap(), 200);
    let offline = trainer_eval(policy, &targets);
    let offline_steps: Vec<u64> = offline["hit_steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();

    let stack = Stack::start(policy, 1);
    let out = fly_window(&stack, &targets, 120);
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    let sitl_steps = reached_steps(&text);
    assert_eq!(
        window_hits(&text),
        offline_steps.len() as u64,
        "{policy}: hits\n{text}"
    );
    let (sitl, eval) = (intervals(&sitl_steps), intervals(&offline_steps));
    assert!(
        !eval.is_empty() && sitl[0].abs_diff(eval[0]) <= 2,
        "{policy}: the first two hits {} vs {} steps apart",
        sitl[0],
        eval[0]
    );
    assert_eq!(
        sitl[1..],
        eval[1..],
        "{policy}: steps between hits, SITL vs trainer eval\n{text}"
    );
    eprintln!(
        "{policy} on set {seed}: trainer eval {} hits, SITL {}, the same steps apart",
        offline_steps.len(),
        sitl_steps.len()
    );
}

#[test]
fn heuristic_through_sitl_hits_what_trainer_eval_reports() {
    check("heuristic", "101");
}

#[test]
fn shipped_neural_policy_through_sitl_hits_what_trainer_eval_reports() {
    check(&shipped_policy("neural"), "102");
}

#[test]
fn shipped_qtable_policy_through_sitl_hits_what_trainer_eval_reports() {
    check(&shipped_policy("qtable"), "103");
}
