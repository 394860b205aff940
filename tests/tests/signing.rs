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

/// The autopilot's own checks, end to end: frames unsigned, signed with another key, the
/// latest good frame again (an immediate replay) and an older one (a stale replay) are each
/// refused by the autopilot (not by a client library) and counted by reason in its report.
#[test]
fn the_autopilot_refuses_and_counts_wrong_keys_and_replays() {
    use mavlink::dialects::common::{COMMAND_LONG_DATA, MavCmd};
    use sitl_link::MavMessage;
    use sitl_link::signing::{Signer, SigningKey};

    let dir = temp_dir("signing-refusals");
    let key_file = dir.join("key.txt");
    std::fs::write(&key_file, "correct horse battery staple\n").unwrap();
    let log = dir.join("autopilot.log");
    let mut stack = Stack::builder("heuristic")
        .autopilot_args(&["--signing-key", key_file.to_str().unwrap()])
        .log(&log)
        .start();
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(Duration::from_secs(10), |m| {
        matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
    })
    .expect("a heartbeat");
    let mut ours = Signer::new(
        SigningKey::from_file_text("correct horse battery staple").unwrap(),
        0,
    );
    let mut theirs = Signer::new(SigningKey::from_file_text("another key").unwrap(), 0);
    // Each frame asks for a different (unsupported, harmless) command, so an ACK names the
    // frame that was obeyed.
    let ask = |command: MavCmd| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        })
    };
    let acked = |gcs: &mut GcsClient, wanted: MavCmd| {
        let mut seen = Vec::new();
        gcs.wait_for(Duration::from_secs(10), |m| match m {
            MavMessage::COMMAND_ACK(a) => {
                seen.push(a.command);
                (a.command == wanted).then_some(())
            }
            _ => None,
        })
        .unwrap_or_else(|| panic!("no ACK for {wanted:?}; saw {seen:?}"));
        seen
    };
    // Frames are handled in the order they arrive, so a refused frame's ACK would come before
    // the good frame's that follows it.
    let unsigned = gcs.encode(&ask(MavCmd::MAV_CMD_USER_1));
    let wrong_key = gcs.encode_signed(&mut theirs, &ask(MavCmd::MAV_CMD_USER_2));
    let good = gcs.encode_signed(&mut ours, &ask(MavCmd::MAV_CMD_USER_3));
    gcs.send_raw(&unsigned);
    gcs.send_raw(&wrong_key);
    gcs.send_raw(&good);
    assert_eq!(
        acked(&mut gcs, MavCmd::MAV_CMD_USER_3),
        [MavCmd::MAV_CMD_USER_3]
    );

    gcs.send_raw(&good);
    let next = gcs.encode_signed(&mut ours, &ask(MavCmd::MAV_CMD_USER_4));
    gcs.send_raw(&next);
    assert_eq!(
        acked(&mut gcs, MavCmd::MAV_CMD_USER_4),
        [MavCmd::MAV_CMD_USER_4],
        "the immediate replay was obeyed"
    );
    gcs.send_raw(&good);
    let last = gcs.encode_signed(&mut ours, &ask(MavCmd::MAV_CMD_USER_5));
    gcs.send_raw(&last);
    assert_eq!(
        acked(&mut gcs, MavCmd::MAV_CMD_USER_5),
        [MavCmd::MAV_CMD_USER_5],
        "the stale replay was obeyed"
    );

    assert!(stack.stop_autopilot().success());
    let text = std::fs::read_to_string(&log).unwrap();
    let line = text
        .lines()
        .find(|l| l.contains("signing refusals"))
        .unwrap_or_else(|| panic!("no signing report in the log:\n{text}"));
    assert!(
        line.contains("unsigned=1 bad_signature=1 replayed=2"),
        "{line}"
    );
}
