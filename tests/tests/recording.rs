//! Rerun recordings: what the autopilot and the trainer write can be read back with the pinned
//! rerun-sdk, holds the entities a viewer shows, and carries the layout it opens with.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::os::unix::process::CommandExt;
use std::process::Command;

use sitl_tests::*;

const FLIGHT_ENTITIES: [&str; 10] = [
    "/world/bounds",
    "/world/drone",
    "/world/drone/thrust",
    "/world/trail",
    "/world/waypoints",
    "/plots/thrust/left",
    "/plots/thrust/right",
    "/plots/pitch_rad",
    "/plots/pitch_rate_radps",
    "/plots/distance_m",
];

/// The flight layout's views: (class, name, origin), by name.
fn flight_views() -> Vec<(String, String, String)> {
    [
        (
            "TimeSeries",
            "distance to the target, m",
            "/plots/distance_m",
        ),
        ("TextLog", "events", "/"),
        ("TimeSeries", "pitch, rad and rad/s", "/plots"),
        ("TimeSeries", "thrust", "/plots/thrust"),
        ("2D", "world", "/world"),
    ]
    .map(|(class, name, origin)| (class.to_owned(), name.to_owned(), origin.to_owned()))
    .to_vec()
}

#[test]
fn autopilot_records_a_sitl_flight() {
    let dir = temp_dir("rrd-autopilot");
    let rrd = dir.join("flight.rrd");
    let mut stack = Stack::builder(&shipped_policy("neural"))
        .autopilot_args(&["--rerun-save", rrd.to_str().unwrap()])
        .start();
    stack.fly_mission(&dir, &[(0.3, 0.2), (-0.3, 0.1), (0.0, -0.2)]);
    assert!(stack.stop_autopilot().success(), "clean exit on SIGTERM");

    let rows = recording_rows(&rrd);
    for entity in FLIGHT_ENTITIES.iter().chain(&["/events", "/policy"]) {
        assert!(rows.contains_key(*entity), "{entity} missing: {rows:?}");
    }
    // The mission's steps at least: three waypoints take seconds of sim time at 100 steps/s.
    let steps = rows["/plots/thrust/left"];
    assert!(steps > 300, "{steps} steps recorded");
    assert_eq!(rows["/plots/thrust/right"], steps);
    assert_eq!(rows["/world/drone"], steps);
    assert!(
        rows["/events"] >= 5,
        "accepted, started, 3 reached/complete: {rows:?}"
    );
    assert!(rows["/world/waypoints"] >= 4, "{rows:?}");
    assert!(
        !rows.contains_key("/world/truth"),
        "a calm sim sends no truth"
    );
    assert_eq!(
        recording_views(&rrd),
        flight_views(),
        "the layout it opens with"
    );
}

/// From a disturbed sim the recording also holds the truth beside the belief: the true drone
/// and the wind, one row a step, and none from a calm sim (the flight above).
#[test]
fn a_disturbed_flight_records_the_truth_and_the_wind_beside_the_estimate() {
    let dir = temp_dir("rrd-truth");
    let rrd = dir.join("storm.rrd");
    let mut stack = Stack::builder(&shipped_policy("neural"))
        .sim_args(&["--disturbances", "storm"])
        .autopilot_args(&["--sensors", "storm", "--rerun-save", rrd.to_str().unwrap()])
        .start();
    stack.fly_mission(&dir, &[(0.2, 0.1)]);
    assert!(stack.stop_autopilot().success(), "clean exit on SIGTERM");
    let rows = recording_rows(&rrd);
    let steps = rows["/world/drone"];
    assert!(steps > 100, "{steps} steps recorded");
    assert_eq!(rows.get("/world/truth"), Some(&steps), "{rows:?}");
    assert_eq!(rows.get("/world/truth/wind"), Some(&steps), "{rows:?}");
}

#[test]
fn trainer_records_an_eval_flight_and_a_learning_curve() {
    let dir = temp_dir("rrd-trainer");
    let set = dir.join("set.csv");
    let made = Command::new(bin("trainer"))
        .args(["targets", "--seed", "101", "--out", set.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", describe(&made));
    let rrd = dir.join("eval.rrd");
    let eval = Command::new(bin("trainer"))
        .args([
            "eval",
            "--policy",
            "heuristic",
            "--targets",
            set.to_str().unwrap(),
        ])
        .args(["--rerun-save", rrd.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(eval.status.success(), "{}", describe(&eval));
    let rows = recording_rows(&rrd);
    for entity in FLIGHT_ENTITIES {
        assert!(rows.contains_key(entity), "{entity} missing: {rows:?}");
    }
    assert_eq!(
        rows["/plots/distance_m"], 12_000,
        "every step of the 120 s flight"
    );
    assert_eq!(recording_views(&rrd), flight_views());

    let config = dir.join("small.toml");
    std::fs::write(&config, "[qlearn]\nepisodes = 400\nepisode_steps = 1000\n").unwrap();
    let curve = dir.join("train.rrd");
    let train = Command::new(bin("trainer"))
        .args(["--config", config.to_str().unwrap(), "train", "qlearn"])
        .args(["--out", dir.join("q.json").to_str().unwrap()])
        .args(["--rerun-save", curve.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(train.status.success(), "{}", describe(&train));
    let rows = recording_rows(&curve);
    for entity in [
        "/curve/hits",
        "/curve/reward",
        "/curve/exploration",
        "/world/drone",
    ] {
        assert!(rows.contains_key(entity), "{entity} missing: {rows:?}");
    }
    assert!(rows["/curve/hits"] >= 100, "{rows:?}");
    let mut training = flight_views();
    training.insert(
        2,
        (
            "TimeSeries".into(),
            "learning curve".into(),
            "/curve".into(),
        ),
    );
    assert_eq!(
        recording_views(&curve),
        training,
        "the flight's views and the curve"
    );
}

#[test]
fn autopilot_streams_live_to_a_rerun_server() {
    let dir = temp_dir("rrd-live");
    let saved = dir.join("live.rrd");
    // The pinned rerun-sdk's own server, saving what it receives (no window needed).
    let rerun = python().parent().unwrap().join("rerun");
    let port = free_tcp_port();
    // Started through Python with SIGINT back at its default: a test run from a shell without
    // job control (as CI may be) inherits SIGINT ignored, and then neither the Python launcher
    // nor the viewer under it would ever hear interrupt_and_wait.
    let mut server = Guard(
        Command::new(python())
            .args([
                "-c",
                "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); \
                 os.execv(sys.argv[1], sys.argv[1:])",
                rerun.to_str().unwrap(),
                "--port",
                &port.to_string(),
                "--save",
                saved.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null())
            // To a file, not a pipe nobody reads (a full pipe would block the server).
            .stderr(std::fs::File::create(dir.join("rerun-server.log")).unwrap())
            // Its own group, so interrupt_and_wait reaches the viewer under the launcher.
            .process_group(0)
            .spawn()
            .unwrap(),
    );
    wait_for_tcp(port);
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let mut stack = Stack::builder(&shipped_policy("neural"))
        .autopilot_args(&["--rerun-connect", &url])
        .start();
    stack.fly_mission(&dir, &[(0.3, 0.2), (-0.3, 0.1)]);
    assert!(stack.stop_autopilot().success(), "clean exit on SIGTERM");
    interrupt_and_wait(&mut server.0);
    let rows = recording_rows(&saved);
    for entity in FLIGHT_ENTITIES {
        assert!(rows.contains_key(entity), "{entity} missing: {rows:?}");
    }
    assert!(rows["/plots/thrust/left"] > 100, "{rows:?}");
    assert_eq!(
        recording_views(&saved),
        flight_views(),
        "the layout reaches the viewer"
    );
}
