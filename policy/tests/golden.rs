//! The seed's heuristic against its recorded flight (`tests/fixtures/golden/`): the thrusts
//! of every step to 1e-9, and heuristic and model together flying the whole flight, hits
//! included.
#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

#[path = "../../vehicle-sim/tests/support/golden.rs"]
mod golden;

use golden::{STATE_TOLERANCE, load, recorded_hits, target_list};
use policy::{Heuristic, Observation, Policy};
use vehicle_sim::{SimConfig, State, TargetQueue, step};

#[test]
fn heuristic_reproduces_the_recorded_thrusts() {
    let rows = load("seed_heuristic.csv");
    let mut heuristic = Heuristic::default();
    let mut state = State::START;
    for row in &rows {
        let thrusts = heuristic.act(&Observation::new(state, row.target_before));
        assert!(
            (thrusts.left - row.thrusts.left).abs() <= STATE_TOLERANCE
                && (thrusts.right - row.thrusts.right).abs() <= STATE_TOLERANCE,
            "step {}: {thrusts:?}, seed {:?}",
            row.step,
            row.thrusts
        );
        state = row.state_after;
    }
}

#[test]
fn closed_loop_heuristic_flies_the_recorded_flight() {
    // Heuristic and model together, from the start state, with nothing taken from the file
    // but the targets: the whole seed flight, hits included.
    let rows = load("seed_heuristic.csv");
    let sim = SimConfig::default();
    let targets = target_list(&rows);
    let mut queue = TargetQueue::new(&targets);
    let mut heuristic = Heuristic::default();
    let mut state = State::START;
    let mut hits = Vec::new();
    for row in &rows {
        let thrusts = heuristic.act(&Observation::new(state, queue.aim()));
        state = step(&sim.model, &state, thrusts);
        for (ours, theirs) in state.to_array().into_iter().zip(row.state_after.to_array()) {
            assert!(
                (ours - theirs).abs() <= STATE_TOLERANCE,
                "step {}",
                row.step
            );
        }
        if queue.update(&sim.world, &state) {
            hits.push(row.step);
        }
    }
    assert_eq!(hits, recorded_hits(&rows));
}
