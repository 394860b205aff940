//! MAVLink 2 signing: with `--signing-key`, pymavlink with the same key gets a mission
//! uploaded and downloaded; without it, or with another key, nothing is done (telemetry,
//! signed, stays readable: the scripts still hear the heartbeat).

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

use sitl_tests::*;

#[test]
fn only_the_right_key_gets_anything_done() {
    let dir = temp_dir("signing");
    let key = dir.join("key.txt");
    std::fs::write(&key, "correct horse battery staple\n").unwrap();
    let wrong = dir.join("wrong.txt");
    std::fs::write(&wrong, "4f".repeat(32)).unwrap();
    let stack = Stack::builder("heuristic")
        .autopilot_args(&["--signing-key", key.to_str().unwrap()])
        .start();
    let connect = stack.connect(0);
    let good = waypoints_csv(&dir, "good.csv", &[(0.2, 0.1), (-0.2, 0.1)]);
    let other = waypoints_csv(&dir, "other.csv", &[(0.5, 0.3)]);
    let upload_unstarted = |csv: &std::path::Path, extra: &[&str]| {
        let mut args = vec!["--no-start", "--timeout", "8"];
        args.extend_from_slice(extra);
        upload(&connect, csv, &args, Duration::from_secs(90))
    };

    let out = upload_unstarted(&good, &["--signing-key", key.to_str().unwrap()]);
    assert!(out.status.success(), "{}", describe(&out));

    // Unsigned: the signed telemetry is readable (the heartbeat is heard), commands are not
    // obeyed. Another key: pymavlink itself refuses our signed frames, and we refuse its.
    let unsigned = upload_unstarted(&other, &[]);
    assert_eq!(unsigned.status.code(), Some(3), "{}", describe(&unsigned));
    assert!(
        stdout(&unsigned).contains("mission upload: no answer"),
        "{}",
        describe(&unsigned)
    );
    let wrong_key = upload_unstarted(&other, &["--signing-key", wrong.to_str().unwrap()]);
    assert_eq!(wrong_key.status.code(), Some(3), "{}", describe(&wrong_key));

    let down = script(
        "download_mission.py",
        &[
            "--connect",
            &connect,
            "--signing-key",
            key.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert!(down.status.success(), "{}", describe(&down));
    assert_eq!(
        stdout(&down).lines().collect::<Vec<_>>(),
        vec!["count 2", "0,1,0.2000,0.1000", "1,1,-0.2000,0.1000"],
        "the refused uploads changed nothing"
    );
}
