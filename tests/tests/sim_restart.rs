//! The sim link: losing vehicle-sim is reported, and a restarted vehicle-sim on the same port is
//! picked up again without restarting the autopilot.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

mod util;

use std::process::{Command, Stdio};
use std::time::Duration;

use util::*;
use vehicle_sim::link::MavMessage;

const WAIT: Duration = Duration::from_secs(10);

fn statustext(gcs: &mut GcsClient, prefix: &str) {
    gcs.statustext_starting(prefix, WAIT);
}

fn sim_time_ms(gcs: &mut GcsClient) -> u32 {
    gcs.wait_for(WAIT, |m| match m {
        MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms),
        _ => None,
    })
    .unwrap()
}

#[test]
fn sim_lost_is_reported_and_a_restarted_sim_is_resynced() {
    let mut stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    let before = sim_time_ms(&mut gcs);
    assert!(sim_time_ms(&mut gcs) >= before, "sim time advances");

    let _ = stack.sim.0.kill();
    let _ = stack.sim.0.wait();
    statustext(&mut gcs, "Sim link lost");

    let restarted = Guard(
        Command::new(bin("vehicle-sim"))
            .args(["--listen", &format!("udpin:127.0.0.1:{}", stack.sim_port)])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    statustext(&mut gcs, "Sim link restored");
    statustext(&mut gcs, "Sim time went back");
    // The same autopilot flies the new sim from its start: sim time runs again from zero.
    let after = sim_time_ms(&mut gcs);
    let later = sim_time_ms(&mut gcs);
    assert!(
        later > after,
        "sim time advances after the restart ({after} -> {later} ms)"
    );
    assert!(
        stack.autopilot.0.try_wait().unwrap().is_none(),
        "the autopilot kept running"
    );
    drop(restarted);
}
