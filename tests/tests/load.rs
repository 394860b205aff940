//! Load: four GCS links at once, one of them flooded with datagrams, while a fifth flies the
//! benchmark in lockstep. The flight hits what `trainer eval --start-state` replays, every hit
//! at the same step, and telemetry keeps flowing to the quiet links.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{HEARTBEAT_DATA, MavAutopilot, MavType};
use sitl_link::MavMessage;
use sitl_tests::*;

#[test]
fn a_flood_on_one_link_changes_neither_the_flight_nor_the_others_telemetry() {
    let dir = temp_dir("load");
    let targets = mission_exact_set(&dir, 101, 200);
    let policy = shipped_policy("qtable");
    let log = dir.join("autopilot.log");
    let mut stack = Stack::builder(&policy).links(5).log(&log).start();
    let stop = Arc::new(AtomicBool::new(false));
    // Links 1 and 2: quiet listeners counting telemetry. Link 3: flooded. Link 4: idle.
    let counters: Vec<Arc<AtomicU64>> = (0..2).map(|_| Arc::new(AtomicU64::new(0))).collect();
    let mut threads = Vec::new();
    for (i, counter) in counters.iter().enumerate() {
        let (counter, stop) = (counter.clone(), stop.clone());
        let port = stack.gcs_ports[1 + i];
        threads.push(std::thread::spawn(move || {
            let mut gcs = GcsClient::listen(port);
            while !stop.load(Ordering::Relaxed) {
                gcs.wait_for(Duration::from_millis(200), |m| {
                    matches!(m, MavMessage::LOCAL_POSITION_NED(_))
                        .then(|| counter.fetch_add(1, Ordering::Relaxed))
                });
            }
        }));
    }
    let flood_port = stack.gcs_ports[3];
    let flood_stop = stop.clone();
    let flooded = Arc::new(AtomicU64::new(0));
    let flood_count = flooded.clone();
    threads.push(std::thread::spawn(move || {
        let mut gcs = GcsClient::listen(flood_port);
        gcs.wait_for(Duration::from_secs(10), |m| {
            matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
        });
        let heartbeat = gcs.encode(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            ..Default::default()
        }));
        let garbage = vec![0x5Au8; 200];
        // About 1,000 datagrams/s: twenty times what a GCS link normally carries.
        while !flood_stop.load(Ordering::Relaxed) {
            let start = Instant::now();
            for _ in 0..10 {
                gcs.send_raw(&heartbeat);
                gcs.send_raw(&garbage);
            }
            flood_count.fetch_add(20, Ordering::Relaxed);
            if let Some(rest) = Duration::from_millis(20).checked_sub(start.elapsed()) {
                // Pacing a sender: there is nothing to await.
                std::thread::sleep(rest);
            }
        }
    }));

    let started = Instant::now();
    // A second more than the 120 s compared (the window opens at the start's ACK, which may
    // come a few steps before the mission's first).
    let text = upload_exact(&stack, &targets, &["--sim-seconds", "121"]);
    let wall = started.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    for thread in threads {
        thread.join().unwrap();
    }
    let (sitl_steps, offline_steps) =
        replay_mission(&policy, &log, &targets, &text, &["--duration-secs", "120"]);
    let hits = offline_steps.len();
    assert!(hits >= 30, "{text}");
    assert_eq!(
        sitl_steps, offline_steps,
        "lockstep hit steps under load vs trainer eval --start-state\n{text}"
    );
    let sent = flooded.load(Ordering::Relaxed);
    for (i, counter) in counters.iter().enumerate() {
        let received = counter.load(Ordering::Relaxed) as f64;
        // 10 Hz of LOCAL_POSITION_NED: at least half of it arrives at the quiet links.
        assert!(
            received >= wall * 10.0 * 0.5,
            "link {}: {received} positions in {wall:.1} s",
            i + 1
        );
    }
    // The flood flooded: at least half its 1,000 datagrams/s went out, and the autopilot read
    // at least half of the garbage ones (each one garbage run in its decode counters).
    assert!(
        sent as f64 >= wall * 500.0,
        "{sent} flood datagrams in {wall:.1} s"
    );
    assert!(stack.stop_autopilot().success());
    let text = std::fs::read_to_string(&log).unwrap();
    let garbage_runs: u64 = text
        .lines()
        .rfind(|l| l.contains("autopilot stopped"))
        .and_then(|l| l.split("gcs_decode: ").nth(1))
        .and_then(|d| d.split("garbage_runs: ").nth(1))
        .and_then(|n| n.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok())
        .unwrap_or_else(|| panic!("no GCS decode counters in the log:\n{text}"));
    assert!(
        garbage_runs * 2 >= sent / 2,
        "the autopilot read {garbage_runs} of {} garbage datagrams",
        sent / 2
    );
    eprintln!(
        "load: {sent} flood datagrams in {wall:.1} s ({garbage_runs} garbage read); {hits} hits as offline"
    );
}
