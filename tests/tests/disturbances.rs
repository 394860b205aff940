//! A disturbed SITL mission replays exactly offline: vehicle-sim and `trainer eval` given the
//! same `--disturbances PRESET --disturbance-seed N` fly the same wind, motors, sensor
//! readings and vehicle at the same step, and the replay joins them where the mission started
//! (the autopilot logs the sim's ground truth there: `--start-state` the true state,
//! `--disturbance-step`, `--start-motors`). One test per family, then all of them together.
//! Each flies 30 s of the mission: enough for a dozen hits; every hit at the same step.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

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

/// The expert plans in the wind the autopilot estimates (perfect sensors: the filter runs
/// for the wind alone), and the replay's estimator joins at the autopilot's.
#[test]
fn an_expert_planning_in_a_breeze_through_sitl_hits_what_trainer_eval_replays() {
    let hits =
        assert_disturbed_sitl_parity(&shipped_policy("expert-current"), 101, 30, "breeze", 12);
    assert!(
        hits >= 10,
        "planning in the wind, it reaches its targets: {hits} in 30 s"
    );
}

/// An expert told its motors' lag (`sluggish`'s 80 ms, `planner.motor_lag_secs`) follows
/// its motors from its own commands, in the autopilot as in `trainer eval`: both start a
/// mission with them at hover.
#[test]
fn an_expert_told_its_motors_lag_through_sitl_hits_what_trainer_eval_replays() {
    let dir = temp_dir("expert-lag");
    let shipped = std::fs::read_to_string(shipped_policy("expert-current")).unwrap();
    let mut file: serde_json::Value = serde_json::from_str(&shipped).unwrap();
    file["planner"]["motor_lag_secs"] = 0.08.into();
    file["planner"]["wind_decay_secs"] = 2.0.into();
    let path = dir.join("expert-lagged.json");
    std::fs::write(&path, serde_json::to_string_pretty(&file).unwrap()).unwrap();
    let hits = assert_disturbed_sitl_parity(path.to_str().unwrap(), 102, 30, "sluggish", 14);
    assert!(
        hits >= 10,
        "planning on its motors' lag, it reaches its targets: {hits} in 30 s"
    );
}

/// A network reading the wind is given the autopilot's estimate (perfect sensors: the filter
/// runs for the wind alone), as `trainer eval` gives it.
#[test]
fn a_network_reading_the_wind_through_sitl_hits_what_trainer_eval_replays() {
    assert_disturbed_sitl_parity(&shipped_policy("distilled-wind"), 103, 30, "gusty", 13);
}

/// The autopilot's estimator reports its wind as PX4's EKF2 does: WIND_COV, north and down.
/// A steady breeze of 0.1 m/s along x with noisy sensors; the heuristic holds home.
#[test]
fn the_estimators_wind_reaches_the_ground_station_in_wind_cov() {
    let dir = temp_dir("wind-cov");
    let world = dir.join("breeze-noisy.toml");
    let noisy = vehicle_sim::Disturbances::preset("noisy").unwrap().sensors;
    let text = format!(
        "seed = 3\n[wind]\nmean_x_mps = 0.1\n[sensors]\nposition_sigma_m = {}\n\
         velocity_sigma_mps = {}\npitch_sigma_rad = {}\npitch_rate_sigma_radps = {}\n",
        noisy.position_sigma_m,
        noisy.velocity_sigma_mps,
        noisy.pitch_sigma_rad,
        noisy.pitch_rate_sigma_radps
    );
    std::fs::write(&world, text).unwrap();
    let world = world.to_str().unwrap();
    let stack = Stack::builder("heuristic")
        .sim_args(&["--disturbances", world])
        .autopilot_args(&["--sensors", world])
        .start();
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    // The filter needs a few seconds of sim time to find the wind; the sim runs faster than
    // real time, WIND_COV comes at 1 Hz of wall time, so reports are many sim seconds apart.
    // One report's error is up to about 0.04 m/s (its own sigma is 0.047): judged alone, one
    // run in ten failed; the mean of four is within 0.03 m/s.
    let mut reports = Vec::new();
    while reports.len() < 4 {
        let settled = gcs.wait_for(Duration::from_secs(60), |message| match message {
            sitl_link::MavMessage::WIND_COV(w) if w.time_usec > 20_000_000 => Some(w.clone()),
            _ => None,
        });
        let wind = settled.expect("a WIND_COV after 20 s of sim time");
        assert!(wind.wind_y == 0.0, "{wind:?}");
        assert!(wind.var_horiz > 0.0 && wind.var_horiz < 0.01, "{wind:?}");
        reports.push(wind);
    }
    let mean = |of: fn(&mavlink::dialects::common::WIND_COV_DATA) -> f32| {
        reports.iter().map(of).sum::<f32>() / reports.len() as f32
    };
    let (north, down) = (mean(|w| w.wind_x), mean(|w| w.wind_z));
    assert!(
        (north - 0.1).abs() < 0.03 && down.abs() < 0.03,
        "mean north {north}, down {down} of {reports:?}"
    );
}
