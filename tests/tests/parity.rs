//! Parity: 120 s of a generated target set flown through SITL (lockstep) is the flight
//! `trainer eval` makes of the same mission: the same hits, each at the same step.
//!
//! Exact, not within a tolerance. Both ends step the same model with the same commands (the
//! sim link carries every state and command as three f32s that sum to the f64 bit for bit,
//! `sitl-link/src/sim.rs`), the waypoints are the set as a mission item carries it (north at 0.1
//! mm, up as an f32: `sitl_tests::mission_exact_set`) and the acceptance radius the
//! autopilot's f64 default; where hits differ, the failure shows the first decision that does. What differs is where the mission starts: SITL flies it
//! from where the hold before it left the drone (the heuristic holds home exactly, a network
//! hovers within millimetres of it). So the autopilot logs that state when it starts the
//! mission (and resets the policy, as `trainer eval` does), and the offline flight replays it
//! from there (`trainer eval --start-state`; `sitl_tests::assert_sitl_parity`, also run on
//! policies exported from Python, tests/tests/python_export.rs, and on the experts,
//! tests/tests/expert.rs). Here: the heuristic and the shipped Q-table, network, distilled
//! networks (one reads the next waypoint, one the current only) and PPO network (an MLP
//! exported from Python).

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

/// The PPO network (`scripts/train-ppo`): an MLP file on its own observation features.
#[test]
fn shipped_ppo_policy_through_sitl_hits_what_trainer_eval_reports() {
    assert_sitl_parity(&shipped_policy("ppo"), 102);
}

/// The network taught by the expert reads the next waypoint (`next_dx_m`, `next_dy_m`).
#[test]
fn shipped_distilled_policy_with_look_ahead_through_sitl_hits_what_trainer_eval_reports() {
    for seed in [101, 102] {
        assert_sitl_parity(&shipped_policy("distilled"), seed);
    }
}

/// The same recipe reading the current waypoint only.
#[test]
fn shipped_current_target_distilled_policy_through_sitl_hits_what_trainer_eval_reports() {
    assert_sitl_parity(&shipped_policy("distilled-current"), 103);
}

/// A short mission to its end: the last waypoint is the look-ahead's hold point in SITL and,
/// with `--hold-at-last`, in `trainer eval`.
#[test]
fn shipped_distilled_policy_flies_a_short_mission_to_its_end_as_trainer_eval() {
    assert_sitl_parity_to_the_end(&shipped_policy("distilled"), 103, 10);
}
