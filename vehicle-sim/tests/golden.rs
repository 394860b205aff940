//! The flight model against trajectories recorded from the seed simulator
//! (`tests/fixtures/golden/`): every state to 1e-9, every hit at its step. Here, beside the
//! model, so `cargo mutants` on vehicle-sim sees them.
#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

#[path = "support/golden.rs"]
mod golden;

use golden::{Row, STATE_TOLERANCE, load, recorded_hits, target_list};
use vehicle_sim::{SimConfig, State, TargetQueue, step};

/// Replays the recorded thrusts through the model; returns the hit steps it produced.
fn replay(rows: &[Row]) -> Vec<usize> {
    let sim = SimConfig::default();
    let targets = target_list(rows);
    let mut queue = TargetQueue::new(&targets);
    let mut state = State::START;
    let mut hits = Vec::new();
    for row in rows {
        assert_eq!(queue.aim(), row.target_before, "step {}: target", row.step);
        state = step(&sim.model, &state, row.thrusts);
        let names = [
            "x",
            "y",
            "velocity_x",
            "velocity_y",
            "pitch",
            "pitch_velocity",
        ];
        for ((name, ours), theirs) in names
            .iter()
            .zip(state.to_array())
            .zip(row.state_after.to_array())
        {
            assert!(
                (ours - theirs).abs() <= STATE_TOLERANCE,
                "step {}: {name} = {ours}, seed {theirs}",
                row.step
            );
        }
        if queue.update(&sim.world, &state) {
            hits.push(row.step);
        }
        // Continue from the seed's own state so one rounding difference cannot grow.
        state = row.state_after;
    }
    hits
}

#[test]
fn model_replays_the_random_thrust_trajectory() {
    let rows = load("seed_random_thrust.csv");
    assert_eq!(rows.len(), 3000);
    let hits = replay(&rows);
    assert!(!hits.is_empty());
    assert_eq!(hits, recorded_hits(&rows));
}

#[test]
fn model_replays_the_heuristic_trajectory() {
    let rows = load("seed_heuristic.csv");
    assert_eq!(rows.len(), 3000);
    let hits = replay(&rows);
    assert!(!hits.is_empty());
    assert_eq!(hits, recorded_hits(&rows));
}

#[test]
fn free_running_model_stays_on_the_recorded_trajectory() {
    // Without re-syncing to the recorded state: errors must not accumulate past tolerance.
    let rows = load("seed_random_thrust.csv");
    let sim = SimConfig::default();
    let mut state = State::START;
    let mut max_error = 0.0f64;
    for row in &rows {
        state = step(&sim.model, &state, row.thrusts);
        for (ours, theirs) in state.to_array().into_iter().zip(row.state_after.to_array()) {
            assert!(
                (ours - theirs).abs() <= STATE_TOLERANCE,
                "step {}",
                row.step
            );
            max_error = max_error.max((ours - theirs).abs());
        }
    }
    eprintln!("largest deviation from the seed over 3000 free-running steps: {max_error:e}");
}

#[test]
fn same_episode_twice_is_bit_identical() {
    let rows = load("seed_random_thrust.csv");
    let sim = SimConfig::default();
    let run = || {
        let mut state = State::START;
        let mut bits = Vec::with_capacity(rows.len() * 6);
        for row in &rows {
            state = step(&sim.model, &state, row.thrusts);
            bits.extend(state.to_array().map(f64::to_bits));
        }
        bits
    };
    assert_eq!(run(), run());
}

/// The model's arithmetic is frozen to the bit: the shipped policies retrain bit for bit and
/// the benchmark table is pinned exactly on top of it, so even a last-place change (a
/// reordered sum, a lost compensation term in the trig kernels) must show. The final state of
/// the free-running random-thrust flight, as bits.
#[test]
fn the_model_is_bit_for_bit_what_it_was() {
    let rows = load("seed_random_thrust.csv");
    let sim = SimConfig::default();
    let mut state = State::START;
    for row in &rows {
        state = step(&sim.model, &state, row.thrusts);
    }
    assert_eq!(state.to_array().map(f64::to_bits), FINAL_STATE_BITS);
}

/// x, y, velocity x, velocity y, pitch, pitch velocity (the flight tumbles: pitch ~ -8538 rad,
/// so the trig reduction is on the path too).
const FINAL_STATE_BITS: [u64; 6] = [
    0xbff3_f0d0_d4d4_4f26,
    0xc03c_0fed_70f6_3807,
    0x3fba_f687_9b92_a4eb,
    0xbff0_0c0b_3324_19a5,
    0xc0c0_ad04_6e68_41a0,
    0xc0a3_f9cb_6015_6278,
];
