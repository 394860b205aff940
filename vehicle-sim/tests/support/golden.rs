//! The seed's recorded trajectories (`tests/fixtures/golden/`, recorded from the seed simulator
//! itself) as rows, for the golden tests of vehicle-sim (the model) and policy (the
//! heuristic). Included by path from both.

use vehicle_sim::{State, Target, Thrusts};

pub const STATE_TOLERANCE: f64 = 1e-9;

pub struct Row {
    pub step: usize,
    pub thrusts: Thrusts,
    pub state_after: State,
    pub target_before: Target,
    pub hit: bool,
}

pub fn load(name: &str) -> Vec<Row> {
    // Read when the test runs (cargo and nextest set it): a test binary cargo reuses from a
    // clone elsewhere, sharing the target directory, reads this clone's files.
    let manifest_dir =
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into());
    let path = format!("{manifest_dir}/../tests/fixtures/golden/{name}");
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
pub fn target_list(rows: &[Row]) -> Vec<Target> {
    let mut targets: Vec<Target> = Vec::new();
    for row in rows {
        if targets.last() != Some(&row.target_before) {
            targets.push(row.target_before);
        }
    }
    // The target chased after the last recorded hit may never show; it cannot matter.
    targets
}

/// The steps the seed recorded a hit at.
pub fn recorded_hits(rows: &[Row]) -> Vec<usize> {
    rows.iter().filter(|r| r.hit).map(|r| r.step).collect()
}
