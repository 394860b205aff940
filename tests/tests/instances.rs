//! Several vehicles as PX4 SITL's `-i N`: `--instance N` gives the autopilot system id N+1, and
//! every instance's GCS link goes to one GCS socket, which flies a mission on each at once.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{MavCmd, MavMissionResult, MavResult};
use sitl_link::MavMessage;
use sitl_tests::*;

const WAIT: Duration = Duration::from_secs(20);

#[test]
fn three_instances_with_three_policies_fly_their_missions_through_one_gcs_socket() {
    // The GCS socket every instance sends to (PX4's 14550, here a free port).
    let mut gcs = GcsClient::listen(0);
    let gcs_port = gcs.socket.local_addr().unwrap().port();
    let policies = [
        "heuristic".to_owned(),
        shipped_policy("qtable"),
        shipped_policy("neural"),
    ];
    // Declared before the processes: removed after they stop.
    let state = temp_dir("instances-state");
    let mut processes = Vec::new();
    for (instance, policy) in policies.iter().enumerate() {
        // Free ports instead of 4560+N (tests never use fixed ports); the instance sets the ids.
        let (sim, sim_port) = start_sim(&["--instance", &instance.to_string(), "--speed", "1"]);
        let autopilot = Command::new(bin("autopilot"))
            .args(state_dir_args(&state.join(instance.to_string())))
            .args(["--instance", &instance.to_string(), "--policy", policy])
            .args(["--sim", &format!("udpout:127.0.0.1:{sim_port}")])
            .args(["--gcs", &format!("udpout:127.0.0.1:{gcs_port}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        processes.push((sim, Guard(autopilot)));
    }
    let systems = [1u8, 2, 3];
    let points = [(0.3, 0.2), (-0.3, 0.1), (0.0, -0.2)];
    for &system in &systems {
        gcs.select(system, WAIT);
        assert_eq!(
            gcs.upload_mission(&points, WAIT),
            MavMissionResult::MAV_MISSION_ACCEPTED,
            "system {system}"
        );
    }
    for &system in &systems {
        gcs.select(system, WAIT);
        assert_eq!(
            gcs.command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7], WAIT),
            MavResult::MAV_RESULT_ACCEPTED,
            "system {system}"
        );
    }
    // All three fly at once (real-time pace): listen to every system until each reached all.
    gcs.select_all();
    let mut reached: BTreeMap<u8, Vec<u16>> = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while reached.values().map(Vec::len).sum::<usize>() < systems.len() * points.len() {
        assert!(Instant::now() < deadline, "reached so far: {reached:?}");
        if let Some((system, seq)) = gcs.wait_for_from(Duration::from_secs(1), |m| match m {
            MavMessage::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        }) {
            reached.entry(system).or_default().push(seq);
        }
    }
    for system in systems {
        assert_eq!(reached[&system], [0, 1, 2], "system {system}");
    }
}
