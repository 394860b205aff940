//! The gcs-scripts' options and CSV forms, against the real binaries: a `lat,lon,alt` CSV,
//! `--radius` (and its default, the vehicle's own) and `--download` of upload_mission.py, and what
//! download_mission.py prints and writes (`--csv`: the waypoints as the autopilot flies them).

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]
#![allow(
    deprecated,
    reason = "frame 6 (GLOBAL_RELATIVE_ALT_INT) is deprecated but what pymavlink scripts send"
)]

use std::path::Path;
use std::time::Duration;

use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavFrame};
use sitl_link::frames::{Home, NedVector, int};
use sitl_tests::*;
use vehicle_sim::{Target, World, targets};

const SCRIPT_TIMEOUT: Duration = Duration::from_secs(90);

/// The mission the autopilot holds, downloaded on GCS link 0 once it is heard (the client
/// comes back too: the port stays held while it lives).
fn stored_mission(stack: &Stack) -> (GcsClient, Vec<MISSION_ITEM_INT_DATA>) {
    let mut gcs = GcsClient::listen(stack.gcs_ports[0]);
    gcs.wait_for(Duration::from_secs(10), |m| {
        matches!(m, sitl_link::MavMessage::HEARTBEAT(_)).then_some(())
    })
    .unwrap();
    let stored = gcs.download_mission(Duration::from_secs(10));
    (gcs, stored)
}

#[test]
fn a_lat_lon_csv_uploads_global_items_with_the_radius_asked_for() {
    let dir = temp_dir("scripts-global");
    let home = Home::default();
    // 0.3 m north and 0.2 m south of home, 0.1 m and 0.25 m up.
    let points = [(0.3, 0.1), (-0.2, 0.25)];
    let mut csv = String::from("lat,lon,alt\n");
    for (north, up) in points {
        let at = home.global_from_ned(NedVector::new(north, 0.0, 0.0));
        csv.push_str(&format!(
            "{:.9},{:.9},{up}\n",
            at.latitude_deg, home.longitude_deg
        ));
    }
    let path = dir.join("global.csv");
    std::fs::write(&path, csv).unwrap();

    let stack = Stack::start("heuristic", 1);
    let out = stack.upload(
        0,
        &path,
        &[
            "--radius",
            "0.25",
            "--download",
            "--no-start",
            "--timeout",
            "30",
        ],
        SCRIPT_TIMEOUT,
    );
    assert!(out.status.success(), "{}", describe(&out));
    let text = stdout(&out);
    let items: Vec<&str> = text.lines().filter(|l| l.starts_with("item ")).collect();
    assert_eq!(items.len(), 2, "--download prints each item:\n{text}");
    assert!(items[0].starts_with("item seq=0 frame=6 "), "{text}");
    assert!(items[1].ends_with("z=0.2500"), "{text}");

    // What the autopilot stored: frame 6, the radius in param2, the points where the CSV put
    // them (to the e7 rounding of degrees, ~1 cm).
    let (gcs, stored) = stored_mission(&stack);
    assert_eq!(stored.len(), 2);
    for (item, (north, up)) in stored.iter().zip(points) {
        assert_eq!(item.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        assert_eq!(item.param2, 0.25, "--radius");
        assert_eq!(item.z, up as f32);
        let ned = home.ned_from_global_relative(
            int::degrees_from_e7(item.x),
            int::degrees_from_e7(item.y),
            f64::from(item.z),
        );
        assert!(
            (ned.x - north).abs() < 0.012 && ned.y.abs() < 0.012,
            "{ned:?}"
        );
    }

    // download_mission.py prints global items as lat,lon,alt (on the port this client held).
    drop(gcs);
    let down = script(
        "download_mission.py",
        &["--connect", &stack.connect(0)],
        SCRIPT_TIMEOUT,
    );
    assert!(down.status.success(), "{}", describe(&down));
    let lines: Vec<String> = stdout(&down).lines().map(str::to_owned).collect();
    assert_eq!(lines[0], "count 2");
    let fields: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(
        (fields[0], fields[1], fields[4]),
        ("1", "6", "0.2500"),
        "{lines:?}"
    );

    // --csv writes where the autopilot flies each item, to the bit; with a warning that
    // trainer eval hits at its own radius, not the items' 0.25 m.
    let flown = dir.join("flown-global.csv");
    let down = download_csv(&stack, &flown);
    assert!(
        stderr(&down).contains("item 1: an acceptance radius of 0.25 m"),
        "{}",
        describe(&down)
    );
    assert_flown_as_the_autopilot_reads(&flown, &stored_mission(&stack).1);

    // Without --radius the items ask for the vehicle's own (param2 0, NAV_ACC_RAD), not an f32 0.1.
    let out = stack.upload(0, &path, &["--no-start", "--timeout", "30"], SCRIPT_TIMEOUT);
    assert!(out.status.success(), "{}", describe(&out));
    let (_gcs, stored) = stored_mission(&stack);
    assert_eq!(stored.len(), 2);
    assert!(stored.iter().all(|item| item.param2 == 0.0), "{stored:?}");
}

#[test]
fn download_csv_writes_a_plain_decimal_mission_as_the_autopilot_flies_it() {
    let dir = temp_dir("scripts-flown");
    // Plain decimals, as a user writes a mission: the items round them (north to 0.1 mm, up
    // to an f32), so trainer eval on this file chases points up to 2e-9 m off.
    let plain = target_set(&dir, 102, 40);
    let stack = Stack::start("heuristic", 1);
    let out = stack.upload(
        0,
        &plain,
        &["--no-start", "--timeout", "30"],
        SCRIPT_TIMEOUT,
    );
    assert!(out.status.success(), "{}", describe(&out));
    let flown = dir.join("flown.csv");
    let down = download_csv(&stack, &flown);
    assert!(
        !stderr(&down).contains("warning"),
        "no holds, the vehicle's radius: {}",
        describe(&down)
    );
    let (_gcs, stored) = stored_mission(&stack);
    assert_eq!(stored.len(), 40);
    assert_flown_as_the_autopilot_reads(&flown, &stored);
    // The file differs from the plain one (else this proves nothing) and is the set the parity
    // tests write by hand (sitl_tests::mission_exact_set).
    assert_ne!(bits(&read_set(&plain)), bits(&read_set(&flown)));
    assert_eq!(
        bits(&read_set(&mission_exact_set(&dir, 102, 40))),
        bits(&read_set(&flown))
    );
}

fn read_set(path: &Path) -> Vec<Target> {
    targets::parse_csv(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Each target's coordinates as bits: equal only when every f64 is the same.
fn bits(set: &[Target]) -> Vec<(u64, u64)> {
    set.iter()
        .map(|t| (t.x_m.to_bits(), t.y_m.to_bits()))
        .collect()
}

/// download_mission.py --csv `path` on GCS link 0; asserts it succeeded.
fn download_csv(stack: &Stack, path: &Path) -> std::process::Output {
    let down = script(
        "download_mission.py",
        &[
            "--connect",
            &stack.connect(0),
            "--csv",
            path.to_str().unwrap(),
        ],
        SCRIPT_TIMEOUT,
    );
    assert!(down.status.success(), "{}", describe(&down));
    down
}

/// The target set at `path` is, bit for bit, where the autopilot's own reading of `stored`
/// (`autopilot::mission::interpret`, with the default home and fence) puts each waypoint.
fn assert_flown_as_the_autopilot_reads(path: &Path, stored: &[MISSION_ITEM_INT_DATA]) {
    let flown: Vec<Target> = stored
        .iter()
        .map(|item| {
            autopilot::mission::interpret(item, &Home::default(), &World::default())
                .unwrap()
                .unwrap()
                .target
        })
        .collect();
    let written = read_set(path);
    assert_eq!(
        bits(&written),
        bits(&flown),
        "written {written:?}\nflown {flown:?}"
    );
}
