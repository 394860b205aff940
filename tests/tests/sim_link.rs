//! The sim link: losing vehicle-sim is reported, a restarted vehicle-sim on the same port is
//! picked up again without restarting the autopilot, and a stalled process (here stopped with
//! SIGSTOP) turns into neither a burst of open-loop steps nor a backlog of stale answers.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use sitl_link::MavMessage;
use sitl_tests::*;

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

/// Waits for a position whose sim time is later than `ms`: a frozen sim fails here.
fn sim_time_after(gcs: &mut GcsClient, ms: u32) -> u32 {
    gcs.wait_for(WAIT, |m| match m {
        MavMessage::LOCAL_POSITION_NED(p) if p.time_boot_ms > ms => Some(p.time_boot_ms),
        _ => None,
    })
    .unwrap_or_else(|| panic!("sim time stays at {ms} ms for {WAIT:?}"))
}

#[test]
fn sim_lost_is_reported_and_a_restarted_sim_is_resynced() {
    let mut stack = Stack::start("heuristic", 1);
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    let before = sim_time_ms(&mut gcs);
    sim_time_after(&mut gcs, before);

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
    sim_time_after(&mut gcs, after);
    assert!(
        stack.autopilot.0.try_wait().unwrap().is_none(),
        "the autopilot kept running"
    );
    drop(restarted);
}

fn signal(child: &Child, name: &str) {
    let pid = child.id().to_string();
    let sent = Command::new("kill").args([name, &pid]).status().unwrap();
    assert!(sent.success(), "kill {name} {pid}");
}

fn fake_peer() -> (UdpSocket, u16) {
    let socket = local_socket(0);
    let port = socket.local_addr().unwrap().port();
    (socket, port)
}

/// Every message in the datagrams arriving on `socket` until `until`, with arrival times.
fn receive_until(socket: &UdpSocket, until: Instant) -> Vec<(Instant, MavMessage)> {
    let mut stats = Default::default();
    let mut buffer = [0u8; 2048];
    let mut out = Vec::new();
    while Instant::now() < until {
        let Ok((n, _)) = socket.recv_from(&mut buffer) else {
            continue;
        };
        let now = Instant::now();
        for frame in sitl_link::decode_datagram(&buffer[..n], &mut stats) {
            out.push((now, frame.message));
        }
    }
    out
}

#[test]
fn after_a_stall_the_autopilot_answers_the_newest_state_only() {
    // The test is the sim: it queues states while the autopilot is stopped.
    let (sim, port) = fake_peer();
    let state = temp_dir("stall-state");
    let autopilot = Guard(
        Command::new(bin("autopilot"))
            .args(state_dir_args(&state))
            .args([
                "--sim",
                &format!("udpout:127.0.0.1:{port}"),
                "--policy",
                "heuristic",
            ])
            // A GCS link to a local port of its own, not the default fixed 14550 / 14540.
            .args(["--gcs", &format!("udpout:127.0.0.1:{}", free_udp_port())])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    // Its first heartbeat says where it is.
    let mut buffer = [0u8; 2048];
    let deadline = Instant::now() + WAIT;
    let autopilot_addr = loop {
        assert!(Instant::now() < deadline, "no heartbeat from the autopilot");
        if let Ok((_, from)) = sim.recv_from(&mut buffer) {
            break from;
        }
    };

    signal(&autopilot.0, "-STOP");
    let header = mavlink::MavHeader {
        system_id: 1,
        component_id: 25,
        sequence: 0,
    };
    let newest_usec = 29 * 10_000;
    for index in 0..30u64 {
        let message =
            sitl_link::state_message(index * 10_000, index, &vehicle_sim::State::START.to_array());
        let bytes = sitl_link::encode(mavlink::MavlinkVersion::V2, header, &message);
        sim.send_to(&bytes, autopilot_addr).unwrap();
    }
    signal(&autopilot.0, "-CONT");

    let answered: Vec<u64> = receive_until(&sim, Instant::now() + Duration::from_secs(1))
        .into_iter()
        .filter_map(|(_, m)| sitl_link::parse_actuators(&m).map(|(t, _)| t))
        .collect();
    assert!(!answered.is_empty(), "the autopilot answered nothing");
    assert!(
        answered.iter().all(|&t| t == newest_usec),
        "answers for stale states: {answered:?}"
    );
}

#[test]
fn after_a_stall_the_real_time_sim_falls_behind_instead_of_bursting() {
    let (stack_sim, sim_port) = start_sim(&["--realtime"]);

    // A peer that only listens (the sim holds its initial command).
    let mut gcs = GcsClient::talk_to(([127, 0, 0, 1], sim_port).into());
    gcs.send(&MavMessage::HEARTBEAT(Default::default()));
    let sim_usec = |messages: &[(Instant, MavMessage)]| {
        messages
            .iter()
            .filter_map(|(at, m)| sitl_link::parse_state(m).map(|(t, _)| (*at, t)))
            .next_back()
            .expect("states from the sim")
    };
    let (before_at, before_usec) = sim_usec(&receive_until(
        &gcs.socket,
        Instant::now() + Duration::from_millis(200),
    ));

    signal(&stack_sim.0, "-STOP");
    // Stopping a process for a while: the stall itself is what is tested.
    std::thread::sleep(Duration::from_millis(500));
    signal(&stack_sim.0, "-CONT");
    let (after_at, after_usec) = sim_usec(&receive_until(
        &gcs.socket,
        Instant::now() + Duration::from_millis(200),
    ));

    let wall_ms = after_at.duration_since(before_at).as_secs_f64() * 1e3;
    let sim_ms = (after_usec - before_usec) as f64 / 1e3;
    // Bursting would have caught up (sim ~ wall); falling behind loses the whole stall.
    assert!(
        sim_ms < wall_ms - 300.0,
        "sim advanced {sim_ms:.0} ms over {wall_ms:.0} ms of wall time with a 500 ms stall"
    );
}
