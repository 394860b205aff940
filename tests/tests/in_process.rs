//! Both services' `run` in this process, on sockets bound to 127.0.0.1:0 and stopped by the
//! test's own shutdown signal: the wiring a binary does, without the binaries.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

use autopilot::service::{self, AutopilotConfig, GcsLink, SimLink};
use mavlink::dialects::common::{MavCmd, MavMissionResult, MavResult};
use sitl_link::MavMessage;
use sitl_tests::GcsClient;
use tokio::net::UdpSocket;
use tokio::sync::oneshot;
use vehicle_sim::SimConfig;
use vehicle_sim::service::{Mode, ServiceConfig};

const WAIT: Duration = Duration::from_secs(20);

#[test]
fn both_services_fly_a_mission_in_process_and_agree_on_the_final_state() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    // The test's GCS, where the autopilot's one GCS link sends (udpout).
    let mut gcs = GcsClient::listen(0);
    let gcs_address = gcs.socket.local_addr().unwrap();
    let (stop_sim, sim_stopped) = oneshot::channel::<()>();
    let (stop_autopilot, autopilot_stopped) = oneshot::channel::<()>();
    let (sim, autopilot) = runtime.block_on(async {
        let sim_socket = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let sim_address = sim_socket.local_addr().unwrap();
        let sim = tokio::spawn(vehicle_sim::service::run(
            sim_socket,
            ServiceConfig::new(SimConfig::default(), Mode::Lockstep),
            async {
                let _ = sim_stopped.await;
            },
        ));
        let link = SimLink {
            socket: UdpSocket::bind("127.0.0.1:0").await.unwrap(),
            address: sim_address,
        };
        let gcs_link = GcsLink {
            socket: UdpSocket::bind("127.0.0.1:0").await.unwrap(),
            default_peer: Some(gcs_address),
        };
        let autopilot = tokio::spawn(service::run(
            AutopilotConfig::default(),
            service::Options::default(),
            Box::new(policy::Heuristic::default()),
            link,
            vec![gcs_link],
            async {
                let _ = autopilot_stopped.await;
            },
        ));
        (sim, autopilot)
    });

    gcs.wait_for(WAIT, |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .expect("the autopilot's heartbeat");
    let points = [(0.2, 0.1), (-0.2, 0.1), (0.0, -0.1)];
    assert_eq!(
        gcs.upload_mission(&points, WAIT),
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_MISSION_START, [0.0; 7], WAIT),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let mut reached = Vec::new();
    while reached.len() < points.len() {
        let seq = gcs
            .wait_for(WAIT, |m| match m {
                MavMessage::MISSION_ITEM_REACHED(r) => Some(r.seq),
                _ => None,
            })
            .expect("every waypoint is reached");
        reached.push(seq);
    }
    assert_eq!(reached, [0, 1, 2]);

    // Stop the autopilot first: the sim then holds the state the autopilot saw last.
    stop_autopilot.send(()).unwrap();
    let autopilot = runtime.block_on(autopilot).unwrap();
    stop_sim.send(()).unwrap();
    let sim = runtime.block_on(sim).unwrap();
    assert_eq!(autopilot.waypoints_reached, 3);
    assert_eq!(autopilot.gcs_decode.errors(), 0);
    assert_eq!(sim.decode.errors(), 0);
    // Lockstep: the sim steps only on an answer, so it is at most the one answer the autopilot
    // sent before it stopped ahead; on the same step, both hold the same state, bit for bit
    // (SIM_STATE carries each f64 as three f32s that sum to it).
    let lead_usec = sim.steps * 10_000 - autopilot.sim_time_usec;
    assert!(
        lead_usec == 0 || lead_usec == 10_000,
        "sim {lead_usec} µs ahead"
    );
    if lead_usec == 0 {
        for (seen, truth) in autopilot
            .final_state
            .to_array()
            .into_iter()
            .zip(sim.final_state.to_array())
        {
            assert_eq!(seen.to_bits(), truth.to_bits(), "{seen} vs {truth}");
        }
    }
}
