//! The flight model and the heuristic against trajectories recorded from the seed simulator
//! (`tests/fixtures/golden/`, recorded from the seed simulator itself).
#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use policy::{Heuristic, Observation, Policy};
use vehicle_sim::{SimConfig, State, Target, TargetQueue, Thrusts, step};

const STATE_TOLERANCE: f64 = 1e-9;

struct Row {
    step: usize,
    thrusts: Thrusts,
    state_after: State,
    target_before: Target,
    hit: bool,
}

fn load(name: &str) -> Vec<Row> {
    let path = format!("{}/fixtures/golden/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "step,thrust_left,thrust_right,x,y,velocity_x,velocity_y,pitch,pitch_velocity,target_x,target_y,hit"
    );
    lines
        .map(|line| {
            let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
            assert_eq!(f.len(), 12, "{path}: {line}");
            Row {
                step: f[0] as usize,
                thrusts: Thrusts::new(f[1], f[2]),
                state_after: State {
                    x_m: f[3],
                    y_m: f[4],
                    velocity_x_mps: f[5],
                    velocity_y_mps: f[6],
                    pitch_rad: f[7],
                    pitch_velocity_radps: f[8],
                },
                target_before: Target::new(f[9], f[10]),
                hit: f[11] == 1.0,
            }
        })
        .collect()
}

/// The distinct targets of a golden file, in the order they were chased.
fn target_list(rows: &[Row]) -> Vec<Target> {
    let mut targets: Vec<Target> = Vec::new();
    for row in rows {
        if targets.last() != Some(&row.target_before) {
            targets.push(row.target_before);
        }
    }
    // The target chased after the last recorded hit may never show; it cannot matter.
    targets
}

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

fn recorded_hits(rows: &[Row]) -> Vec<usize> {
    rows.iter().filter(|r| r.hit).map(|r| r.step).collect()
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
fn heuristic_reproduces_the_recorded_thrusts() {
    let rows = load("seed_heuristic.csv");
    let mut heuristic = Heuristic::default();
    let mut state = State::START;
    for row in &rows {
        let thrusts = heuristic.act(&Observation {
            state,
            target: row.target_before,
        });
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
        let thrusts = heuristic.act(&Observation {
            state,
            target: queue.aim(),
        });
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
