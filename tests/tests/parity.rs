//! Parity: 120 s of a generated target set flown through SITL (lockstep) hits what
//! `trainer eval` reports for the same policy and set, within 10%.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use sitl_tests::*;

fn eval_hits(policy: &str, targets: &std::path::Path) -> u64 {
    trainer_eval(policy, targets)["hits"].as_u64().unwrap()
}

fn sitl_hits(policy: &str, targets: &std::path::Path) -> u64 {
    let stack = Stack::start(policy, 1);
    let out = fly_window(&stack, targets, 120);
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    window_hits(&text)
}

fn check(policy: &str, seed: &str) {
    let dir = temp_dir(&format!("parity-{seed}"));
    let targets = target_set(&dir, seed.parse().unwrap(), 200);
    let offline = eval_hits(policy, &targets);
    let through_sitl = sitl_hits(policy, &targets);
    let tolerance = (offline as f64 * 0.1).max(1.0);
    assert!(
        (through_sitl as f64 - offline as f64).abs() <= tolerance,
        "{policy}: trainer eval {offline} hits, SITL {through_sitl}"
    );
    eprintln!("{policy} on set {seed}: trainer eval {offline} hits, SITL {through_sitl}");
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
