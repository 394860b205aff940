//! Mission files through the real scripts: a QGroundControl plan uploaded, flown, downloaded
//! to a plan again and compared item by item, and benchmarked offline by `trainer eval
//! --targets` at the same steps as its SITL flight; real QGroundControl plans refused with
//! their reason; complex items refused before anything is sent; the scripts' reader and the
//! Rust one agreeing; MAVSDK flying a plan's waypoints.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::path::Path;
use std::time::Duration;

use mavlink::dialects::common::MISSION_ITEM_INT_DATA;
use sitl_link::mission_file::{self, Format};
use sitl_tests::*;

fn items_of(path: &Path) -> Vec<MISSION_ITEM_INT_DATA> {
    let text = std::fs::read_to_string(path).unwrap();
    mission_file::parse(Format::detect(path, &text), &text)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .items
}

/// An item's fields as comparable bits (NaN params compare equal to NaN).
fn bits(item: &MISSION_ITEM_INT_DATA) -> (u8, u16, [u32; 4], i32, i32, u32, u8) {
    (
        item.frame as u8,
        item.command as u16,
        [item.param1, item.param2, item.param3, item.param4].map(f32::to_bits),
        item.x,
        item.y,
        item.z.to_bits(),
        item.autocontinue,
    )
}

/// gcs-scripts/demo_mission.plan has what QGroundControl puts in a PX4 plan: a takeoff, a
/// DO_CHANGE_SPEED in MAV_FRAME_MISSION, waypoints relative to home and one above mean sea
/// level, a return. Its eight waypoints are flown (the rest stored and skipped), it downloads
/// as the same items, and `trainer eval --targets` of the plan hits each waypoint at the step
/// the SITL flight did.
#[test]
fn a_qgroundcontrol_plan_flies_downloads_item_for_item_and_replays_offline() {
    let dir = temp_dir("plan-round-trip");
    let policy = shipped_policy("distilled");
    let plan = repo().join("gcs-scripts/demo_mission.plan");
    let log = dir.join("autopilot.log");
    let mut stack = Stack::builder(&policy).log(&log).trace_decisions().start();
    let text = upload_exact(&stack, &plan, &[]);
    assert!(text.contains("complete t="), "{text}");

    let back = dir.join("back.plan");
    let down = script(
        "download_mission.py",
        &[
            "--connect",
            &stack.connect(0),
            "--out",
            back.to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert!(down.status.success(), "{}", describe(&down));
    let (sent, stored) = (items_of(&plan), items_of(&back));
    assert_eq!(sent.len(), 11);
    assert_eq!(
        sent.iter().map(bits).collect::<Vec<_>>(),
        stored.iter().map(bits).collect::<Vec<_>>(),
        "the plan downloaded item for item"
    );
    stack.stop_autopilot();

    let (sitl_steps, offline_steps) = replay_mission(
        &policy,
        &log,
        &plan,
        &text,
        &["--hold-at-last", "--duration-secs", "120"],
    );
    assert_eq!(sitl_steps.len(), 8, "every waypoint reached\n{text}");
    assert_eq!(
        sitl_steps, offline_steps,
        "hit steps through SITL vs trainer eval --targets demo_mission.plan\n{text}"
    );
}

/// QGroundControl's own PX4 SITL plan flies at 20 m, 111 m north and 75 m east of home: parsed
/// whole, then refused by the autopilot with its reason (the first item off the plane).
#[test]
fn a_real_qgroundcontrol_plan_off_the_plane_is_refused_with_its_reason() {
    let stack = Stack::start("heuristic", 1);
    let plan = repo().join("tests/data/qgroundcontrol/simple_square.plan");
    let out = stack.upload(0, &plan, &["--no-start"], Duration::from_secs(60));
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    let said = stdout(&out);
    assert!(
        said.contains("MAV_MISSION_INVALID_PARAM6_Y")
            && said.contains("item 1: ")
            && said.contains("off the 2D plane"),
        "{said}"
    );
}

/// A survey is expanded by QGroundControl only as it uploads: the script names it and sends
/// nothing (the connection string goes nowhere; it is never opened).
#[test]
fn a_plan_with_a_complex_item_is_refused_by_name_before_anything_is_sent() {
    let dir = temp_dir("plan-survey");
    let plan = dir.join("survey.plan");
    std::fs::write(
        &plan,
        r#"{"fileType": "Plan", "mission": {"items": [
            {"type": "ComplexItem", "complexItemType": "survey"}]}}"#,
    )
    .unwrap();
    let out = script(
        "upload_mission.py",
        &[
            plan.to_str().unwrap(),
            "--connect",
            "udpin:127.0.0.1:9",
            "--timeout",
            "5",
        ],
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    assert!(
        stderr(&out).contains("mission item 0: a 'survey' complex item"),
        "{}",
        describe(&out)
    );
}

/// The scripts' reader (gcs-scripts/mission_files.py) and the Rust one (`sitl_link::
/// mission_file`, which `trainer eval --targets` uses) give the same items, encoded to the
/// same integers, for QGroundControl's and Mission Planner's files and the shipped examples.
#[test]
fn the_python_and_rust_readers_agree_item_for_item() {
    let files = [
        "tests/data/qgroundcontrol/simple_square.plan",
        "tests/data/qgroundcontrol/PX4SITL-PX4-MultiRotor.plan",
        "tests/data/qgroundcontrol/MissionPlanner.waypoints",
        "gcs-scripts/demo_mission.plan",
        "gcs-scripts/demo_mission.waypoints",
    ];
    let code = "import math, struct, sys; sys.path.insert(0, sys.argv[1]); import mission_files as m\n\
                f32 = lambda v: struct.unpack('<I', struct.pack('<f', v))[0]\n\
                for path in sys.argv[2:]:\n\
                \x20   for i in m.read_mission(path).items:\n\
                \x20       print(i.frame, i.command, *(f32(p) for p in (i.param1, i.param2, i.param3, i.param4)), \
                m.encode_xy(i.frame, i.x), m.encode_xy(i.frame, i.y), f32(i.z), i.autocontinue)\n";
    let out = std::process::Command::new(python())
        .args(["-c", code])
        .arg(repo().join("gcs-scripts"))
        .args(files.iter().map(|f| repo().join(f)))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", describe(&out));
    let python_rows: Vec<String> = stdout(&out).lines().map(str::to_owned).collect();
    let rust_rows: Vec<String> = files
        .iter()
        .flat_map(|f| items_of(&repo().join(f)))
        .map(|item| {
            let (frame, command, params, x, y, z, autocontinue) = bits(&item);
            // NaN's payload may differ between the two (Python packs its own NaN): compare as NaN.
            let nan = f32::NAN.to_bits();
            let params = params.map(|p| if f32::from_bits(p).is_nan() { nan } else { p });
            let z = if f32::from_bits(z).is_nan() { nan } else { z };
            format!(
                "{frame} {command} {} {} {} {} {x} {y} {z} {autocontinue}",
                params[0], params[1], params[2], params[3]
            )
        })
        .collect();
    let python_rows: Vec<String> = python_rows
        .iter()
        .map(|row| {
            let nan = f32::NAN.to_bits();
            row.split(' ')
                .enumerate()
                .map(|(i, v)| match (i, v.parse::<u32>()) {
                    (2..=5 | 8, Ok(bits)) if f32::from_bits(bits).is_nan() => nan.to_string(),
                    _ => v.to_owned(),
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    assert_eq!(python_rows, rust_rows);
}

/// MAVSDK's missions are waypoints only: fly_mission_mavsdk.py takes the plan's eight
/// NAV_WAYPOINTs (the one above mean sea level placed through the home's altitude) and flies
/// them to the end.
#[test]
fn mavsdk_flies_the_waypoints_of_a_plan() {
    let stack = Stack::start(&shipped_policy("distilled"), 1);
    let plan = repo().join("gcs-scripts/demo_mission.plan");
    let connect = format!("udpin://127.0.0.1:{}", stack.gcs_ports[0]);
    let out = script(
        "fly_mission_mavsdk.py",
        &[
            plan.to_str().unwrap(),
            "--connect",
            &connect,
            "--timeout",
            "100",
        ],
        Duration::from_secs(150),
    );
    let text = stdout(&out);
    assert!(out.status.success(), "{}", describe(&out));
    assert!(text.contains("uploaded 8 items"), "{text}");
    assert!(
        text.contains("progress 8/8") && text.trim_end().ends_with("finished"),
        "{text}"
    );
}
