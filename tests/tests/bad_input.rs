//! Bad input to the binaries: malformed config and policy files stop them before any socket
//! opens, with the file, the field and the reason; garbage on the sim port changes nothing.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::process::Command;

use sitl_link::MavMessage;
use sitl_tests::*;
use vehicle_sim::Thrusts;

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
    // The error chain names each cause once (the parser's message is not repeated).
    let last = message
        .lines()
        .rfind(|l| !l.trim().is_empty())
        .unwrap_or("");
    assert_eq!(
        message.matches(last.trim()).count(),
        1,
        "{program} {args:?}: {message}"
    );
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
    let syntax = write("syntax.toml", "[link\n");
    for program in ["autopilot", "vehicle-sim"] {
        refused(
            program,
            &["--config", &syntax],
            &["syntax.toml", "unclosed table"],
        );
    }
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
    let stack = Stack::start("heuristic", 1);
    drop(stack.autopilot);
    let mut sim = SimClient::new(stack.sim_port);
    let (t0, _) = sim.exchange(&MavMessage::HEARTBEAT(Default::default()));
    let good = sim.encode(&SimClient::actuators(t0, Thrusts::HALF));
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
        sim.send_raw(&garbage);
    }
    // The same good command still steps the sim exactly once.
    let (t1, state) = sim.exchange_raw(&good);
    assert_eq!(t1, t0 + 10_000);
    assert!(state.is_finite());
}
