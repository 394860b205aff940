//! Bad input to the binaries: malformed config and policy files stop them before any socket
//! opens, with the file, the field and the reason; garbage on the sim port changes nothing.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

mod util;

use std::process::Command;

use util::*;
use vehicle_sim::Thrusts;
use vehicle_sim::link::{self, MavMessage};

fn refused(program: &str, args: &[&str], expected: &[&str]) {
    let out = Command::new(bin(program)).args(args).output().unwrap();
    assert!(
        !out.status.success(),
        "{program} {args:?} accepted:\n{}",
        describe(&out)
    );
    let message = String::from_utf8_lossy(&out.stderr);
    for part in expected {
        assert!(
            message.contains(part),
            "{program} {args:?}: {part:?} missing from {message}"
        );
    }
    assert!(!message.contains("panicked"), "{message}");
}

#[test]
fn malformed_files_are_refused_before_any_socket() {
    let dir = temp_dir("bad-files");
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path.to_str().unwrap().to_owned()
    };
    // A port nothing listens on: the processes must exit before they would use it.
    let sim = "udpout:127.0.0.1:9";
    let bad_link = write("link.toml", "[link]\nsim_retry_ms = 0\n");
    refused(
        "autopilot",
        &["--config", &bad_link, "--sim", sim],
        &["link.toml", "link.sim_retry_ms", ">= 1"],
    );
    let unknown = write("unknown.toml", "[home]\nlatitude = 1.0\n");
    refused(
        "autopilot",
        &["--config", &unknown, "--sim", sim],
        &["unknown.toml", "latitude"],
    );
    let fence = write("fence.toml", "[geofence]\nx_min_m = 2.0\n");
    refused(
        "autopilot",
        &["--config", &fence, "--sim", sim],
        &["fence.toml", "geofence.x_min_m"],
    );
    let truncated = write("truncated.json", "{\"kind\": \"neural\", \"format_ver");
    refused(
        "autopilot",
        &["--policy", &truncated, "--sim", sim],
        &["truncated.json", "JSON"],
    );
    let kind = write("kind.json", "{\"kind\": \"lookup\", \"format_version\": 1}");
    refused(
        "autopilot",
        &["--policy", &kind, "--sim", sim],
        &["kind.json", "lookup"],
    );
    refused(
        "autopilot",
        &["--policy", "missing.json", "--sim", sim],
        &["missing.json"],
    );
    refused(
        "autopilot",
        &["--sim", "tcp:1.2.3.4:5"],
        &["--sim", "tcp:1.2.3.4:5"],
    );
    let model = write("model.toml", "[model]\ndt_secs = -0.01\n");
    refused(
        "vehicle-sim",
        &["--config", &model, "--listen", "udpin:127.0.0.1:0"],
        &["model.toml", "model.dt_secs"],
    );
    let typo = write("typo.toml", "[world]\nhit_radius = 0.2\n");
    refused(
        "vehicle-sim",
        &["--config", &typo, "--listen", "udpin:127.0.0.1:0"],
        &["typo.toml", "hit_radius"],
    );
    refused(
        "vehicle-sim",
        &[
            "--speed",
            "0",
            "--realtime",
            "--listen",
            "udpin:127.0.0.1:0",
        ],
        &["--speed"],
    );
}

#[test]
fn garbage_on_the_sim_port_changes_nothing() {
    let stack = Stack::start_with("heuristic", 1, &[]);
    drop(stack.autopilot);
    let socket = local_socket(0);
    let sim = format!("127.0.0.1:{}", stack.sim_port);
    let header = mavlink::MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let encode = |m: &MavMessage| link::encode(mavlink::MavlinkVersion::V2, header, m);
    let mut buffer = [0u8; 2048];
    let mut stats = link::DecodeStats::default();
    let mut state_after = |bytes: &[u8]| {
        socket.send_to(bytes, &sim).unwrap();
        for _ in 0..25 {
            let Ok((n, _)) = socket.recv_from(&mut buffer) else {
                continue;
            };
            for frame in link::decode_datagram(&buffer[..n], &mut stats) {
                if let Some(found) = link::parse_state(&frame.message) {
                    return found;
                }
            }
        }
        panic!("no state from vehicle-sim");
    };
    let (t0, _) = state_after(&encode(&MavMessage::HEARTBEAT(Default::default())));
    let good = encode(&link::actuator_message(t0, Thrusts::HALF));
    let mut bad_crc = good.clone();
    let last = bad_crc.len() - 1;
    bad_crc[last] ^= 0x0F;
    let mut v1_unknown = vec![0xFE, 3, 0, 1, 1, 250, 1, 2, 3, 0, 0];
    v1_unknown.extend([0u8; 4]);
    for garbage in [
        vec![0u8; 1500],
        bad_crc,
        good[..7].to_vec(),
        v1_unknown,
        b"\xFD\xFF\x00".to_vec(),
    ] {
        socket.send_to(&garbage, &sim).unwrap();
    }
    // The same good command still steps the sim exactly once.
    let (t1, state) = state_after(&good);
    assert_eq!(t1, t0 + 10_000);
    assert!(state.is_finite());
}
