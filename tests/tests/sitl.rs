//! End-to-end: vehicle-sim and autopilot started as real processes on free ports (lockstep),
//! flown by the pymavlink scripts in gcs-scripts/ from the pinned venv.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

use sitl_tests::*;

const SCRIPT_TIMEOUT: Duration = Duration::from_secs(120);

#[test]
fn pymavlink_mission_is_flown_and_every_waypoint_reported() {
    let stack = Stack::start(&shipped_policy("neural"), 1);
    let dir = temp_dir("fly");
    let points = [
        (0.3, 0.2),
        (-0.3, 0.1),
        (0.0, -0.2),
        (0.5, 0.3),
        (-0.5, -0.3),
    ];
    let csv = waypoints_csv(&dir, "wp.csv", &points);
    let out = upload(
        &stack.connect(0),
        &csv,
        &["--timeout", "100"],
        SCRIPT_TIMEOUT,
    );
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    assert!(text.contains("uploaded 5 items"), "{text}");
    assert_eq!(reached_seqs(&text), vec![0, 1, 2, 3, 4], "{text}");
    assert!(text.lines().any(|l| l.starts_with("complete t=")), "{text}");
}

#[test]
fn download_returns_what_was_uploaded() {
    let stack = Stack::start(&shipped_policy("qtable"), 1);
    let dir = temp_dir("download");
    let points = [(0.1234, 0.2), (-0.61, -0.35), (0.0, 0.0)];
    let csv = waypoints_csv(&dir, "wp.csv", &points);
    let connect = stack.connect(0);
    let up = upload(&connect, &csv, &["--no-start"], SCRIPT_TIMEOUT);
    assert!(up.status.success(), "{}", describe(&up));
    let down = script(
        "download_mission.py",
        &["--connect", &connect],
        SCRIPT_TIMEOUT,
    );
    assert!(down.status.success(), "{}", describe(&down));
    let expected: Vec<String> = std::iter::once("count 3".to_owned())
        .chain(
            points
                .iter()
                .enumerate()
                .map(|(i, (x, y))| format!("{i},1,{x:.4},{y:.4}")),
        )
        .collect();
    assert_eq!(stdout(&down).lines().collect::<Vec<_>>(), expected);
}

#[test]
fn invalid_item_is_refused_and_the_old_mission_stays() {
    let stack = Stack::start("heuristic", 1);
    let dir = temp_dir("refuse");
    let connect = stack.connect(0);
    let good = waypoints_csv(&dir, "good.csv", &[(0.2, 0.1), (-0.2, 0.1)]);
    let up = upload(&connect, &good, &["--no-start"], SCRIPT_TIMEOUT);
    assert!(up.status.success(), "{}", describe(&up));
    // Second item 2 m north: outside the geofence (the world's x in [-0.75, 0.75]).
    let bad = waypoints_csv(&dir, "bad.csv", &[(0.1, 0.1), (2.0, 0.1), (0.3, 0.3)]);
    let refused = upload(&connect, &bad, &["--no-start"], SCRIPT_TIMEOUT);
    assert_eq!(refused.status.code(), Some(2), "{}", describe(&refused));
    let text = stdout(&refused);
    assert!(
        text.contains("refused: MAV_MISSION_INVALID_PARAM5_X"),
        "{text}"
    );
    assert!(text.contains("geofence"), "the STATUSTEXT says why: {text}");
    let down = script(
        "download_mission.py",
        &["--connect", &connect],
        SCRIPT_TIMEOUT,
    );
    assert!(down.status.success(), "{}", describe(&down));
    assert_eq!(
        stdout(&down).lines().collect::<Vec<_>>(),
        vec!["count 2", "0,1,0.2000,0.1000", "1,1,-0.2000,0.1000"]
    );
}

#[test]
fn upload_while_flying_replaces_the_mission() {
    // Two GCS links: one flies a long mission, the other replaces it mid-flight.
    // The seed's heuristic often leaves the screen for good; the shipped network does not.
    let stack = Stack::start(&shipped_policy("neural"), 2);
    let dir = temp_dir("replace");
    let long: Vec<(f64, f64)> = (0..200)
        .map(|i| if i % 2 == 0 { (0.5, 0.3) } else { (-0.5, -0.3) })
        .collect();
    let long_csv = waypoints_csv(&dir, "long.csv", &long);
    let mut first = spawn_script(
        "upload_mission.py",
        &upload_args(&stack.connect(0), &long_csv, &["--timeout", "100"]),
    );
    // Wait for the first mission to be under way: its first reached line.
    let mut reader = std::io::BufReader::new(first.stdout.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = std::io::BufRead::read_line(&mut reader, &mut line).unwrap();
        assert!(n > 0, "first mission ended early:\n{seen}");
        seen.push_str(&line);
        if line.starts_with("reached seq=0") {
            break;
        }
    }
    let replacement = [(0.1, 0.1), (-0.1, 0.2), (0.2, -0.1)];
    let csv = waypoints_csv(&dir, "replacement.csv", &replacement);
    let out = upload(
        &stack.connect(1),
        &csv,
        &["--timeout", "100"],
        SCRIPT_TIMEOUT,
    );
    let _ = first.kill();
    let _ = first.wait();
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    assert_eq!(reached_seqs(&text), vec![0, 1, 2], "{text}");
    let down = script(
        "download_mission.py",
        &["--connect", &stack.connect(1)],
        SCRIPT_TIMEOUT,
    );
    assert!(
        stdout(&down).starts_with("count 3\n"),
        "{}",
        describe(&down)
    );
}

#[test]
fn mavsdk_discovers_arms_uploads_and_follows_the_mission() {
    let stack = Stack::start(&shipped_policy("neural"), 1);
    let dir = temp_dir("mavsdk");
    let csv = waypoints_csv(
        &dir,
        "wp.csv",
        &[(0.3, 0.2), (-0.3, 0.1), (0.0, -0.2), (0.5, 0.3)],
    );
    let connect = format!("udpin://127.0.0.1:{}", stack.gcs_ports[0]);
    let out = script(
        "fly_mission_mavsdk.py",
        &[
            csv.to_str().unwrap(),
            "--connect",
            &connect,
            "--timeout",
            "100",
        ],
        SCRIPT_TIMEOUT,
    );
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    assert!(text.contains("autopilot found (system 1)"), "{text}");
    let telemetry = text
        .lines()
        .find(|l| l.starts_with("armed="))
        .unwrap_or_default();
    assert!(
        telemetry.starts_with("armed=True in_air=True position north="),
        "{text}"
    );
    // Hovering at home before the mission: position and pitch are real numbers near zero.
    let numbers: Vec<f64> = telemetry
        .split(['=', ' '])
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(numbers.len(), 3, "{telemetry}");
    assert!(
        numbers[0].abs() < 0.3 && numbers[1].abs() < 0.3 && numbers[2].abs() < 30.0,
        "{telemetry}"
    );
    assert!(text.contains("uploaded 4 items"), "{text}");
    assert!(
        text.contains("progress 4/4") && text.trim_end().ends_with("finished"),
        "{text}"
    );
}

#[test]
fn watch_prints_position_attitude_and_progress() {
    let stack = Stack::start(&shipped_policy("neural"), 1);
    let out = script(
        "watch.py",
        &["--connect", &stack.connect(0), "--seconds", "2.5"],
        SCRIPT_TIMEOUT,
    );
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    let line = text.lines().last().unwrap_or_default();
    for part in [
        "north=",
        "up=",
        "pitch=",
        "mission 0/0 no mission",
        "reached 0",
    ] {
        assert!(line.contains(part), "{part} missing in {line:?}\n{text}");
    }
}
