//! Nothing lost on restart: the mission and the parameters set through MAVLink are in the
//! autopilot's state directory, come back after a SIGKILL, and a damaged state file is refused.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

use sitl_link::MavMessage;
use sitl_tests::*;

const SCRIPT_TIMEOUT: Duration = Duration::from_secs(60);

fn start(state: &std::path::Path) -> Stack {
    Stack::builder("heuristic")
        .autopilot_args(&["--state-dir", state.to_str().unwrap()])
        .start()
}

fn download(stack: &Stack) -> String {
    let out = script(
        "download_mission.py",
        &["--connect", &stack.connect(0)],
        SCRIPT_TIMEOUT,
    );
    assert!(out.status.success(), "{}", describe(&out));
    stdout(&out)
}

fn param(stack: &Stack, name: &str) -> String {
    let out = script(
        "params.py",
        &["--connect", &stack.connect(0), name],
        SCRIPT_TIMEOUT,
    );
    assert!(out.status.success(), "{}", describe(&out));
    stdout(&out).trim().to_owned()
}

#[test]
fn the_mission_and_parameters_survive_a_sigkill_and_a_damaged_file_is_refused() {
    let dir = temp_dir("restart");
    let state = dir.join("state");
    let stack = start(&state);
    let csv = waypoints_csv(&dir, "wp.csv", &[(0.2, 0.1), (-0.3, -0.2), (0.5, 0.3)]);
    let up = stack.upload(0, &csv, &["--no-start"], SCRIPT_TIMEOUT);
    assert!(up.status.success(), "{}", describe(&up));
    let set = script(
        "params.py",
        &["--connect", &stack.connect(0), "NAV_ACC_RAD", "0.25"],
        SCRIPT_TIMEOUT,
    );
    assert!(set.status.success(), "{}", describe(&set));
    let before = download(&stack);
    assert!(before.starts_with("count 3\n"), "{before}");
    drop(stack); // SIGKILL: no chance to save anything at exit

    let stack = start(&state);
    assert_eq!(download(&stack), before, "the same mission downloads");
    assert_eq!(param(&stack, "NAV_ACC_RAD"), "NAV_ACC_RAD = 0.25");
    drop(stack);

    // A truncated mission file and a corrupt parameter file: refused, moved aside, defaults.
    let mission = std::fs::read_to_string(state.join("mission.json")).unwrap();
    std::fs::write(state.join("mission.json"), &mission[..mission.len() / 2]).unwrap();
    std::fs::write(state.join("params.toml"), "NAV_ACC_RAD = [1, 2\n").unwrap();
    let stack = start(&state);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    // Announced to the GCS ("State file PATH refused (why); moved to ...", in chunks).
    let refused = gcs.statustext_starting("State file", Duration::from_secs(15));
    assert!(refused.contains(state.to_str().unwrap()), "{refused}");
    gcs.wait_for(Duration::from_secs(5), |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    drop(gcs);
    assert!(
        download(&stack).starts_with("count 0"),
        "starts without the damaged mission"
    );
    assert_eq!(param(&stack, "NAV_ACC_RAD"), "NAV_ACC_RAD = 0.1");
    let aside: Vec<String> = std::fs::read_dir(&state)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.contains(".refused-"))
        .collect();
    assert_eq!(aside.len(), 2, "{aside:?}");
}
