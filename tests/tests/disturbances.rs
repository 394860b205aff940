//! A disturbed SITL mission replays exactly offline: vehicle-sim and `trainer eval` given the
//! same `--disturbances PRESET --disturbance-seed N` fly the same wind, motors, sensor
//! readings and vehicle at the same step, and the replay joins them where the mission started
//! (the autopilot logs the sim's ground truth there: `--start-state` the true state,
//! `--disturbance-step`, `--start-motors`). One test per family, then all of them together.
//! Each flies 30 s of the mission: enough for a dozen hits; every hit at the same step.

use sitl_tests::*;

/// The network taught by the expert: the policy the presets are calibrated on.
fn distilled() -> String {
    shipped_policy("distilled")
}

#[test]
fn gusty_wind_through_sitl_hits_what_trainer_eval_replays() {
    assert_disturbed_sitl_parity(&distilled(), 101, 30, "gusty", 7);
}

#[test]
fn sluggish_motors_through_sitl_hit_what_trainer_eval_replays() {
    assert_disturbed_sitl_parity(&distilled(), 102, 30, "sluggish", 8);
}

#[test]
fn noisy_sensors_through_sitl_hit_what_trainer_eval_replays() {
    assert_disturbed_sitl_parity(&distilled(), 103, 30, "noisy", 9);
}

#[test]
fn a_randomised_vehicle_through_sitl_hits_what_trainer_eval_replays() {
    assert_disturbed_sitl_parity(&distilled(), 101, 30, "heavy", 10);
}

#[test]
fn a_storm_through_sitl_hits_what_trainer_eval_replays() {
    assert_disturbed_sitl_parity(&distilled(), 102, 30, "storm", 11);
}
