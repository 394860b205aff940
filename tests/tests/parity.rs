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
//! between hits is the same to the step. The check is `sitl_tests::assert_sitl_parity` (also
//! run on a policy exported from Python, tests/tests/python_export.rs), here on the heuristic
//! and the shipped Q-table, network and distilled network (the experts: tests/tests/expert.rs,
//! where a sampling planner turns the start's millimetres into other plans).

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use sitl_tests::*;

#[test]
fn heuristic_through_sitl_hits_what_trainer_eval_reports() {
    assert_sitl_parity("heuristic", 101);
}

#[test]
fn shipped_neural_policy_through_sitl_hits_what_trainer_eval_reports() {
    assert_sitl_parity(&shipped_policy("neural"), 102);
}

#[test]
fn shipped_qtable_policy_through_sitl_hits_what_trainer_eval_reports() {
    assert_sitl_parity(&shipped_policy("qtable"), 103);
}

/// The network taught by the expert reads the next waypoint (`next_dx_m`, `next_dy_m`).
/// Unlike the evolved network it does not pull the millimetres between its hold's hover and
/// rest at home back in: the same hits, each interval within two steps (the look-ahead feed
/// itself is exact: tests/tests/python_export.rs).
#[test]
fn shipped_distilled_policy_with_look_ahead_through_sitl_hits_what_trainer_eval_reports() {
    for seed in [101, 102] {
        assert_sitl_parity_within(&shipped_policy("distilled"), seed, 2);
    }
}
