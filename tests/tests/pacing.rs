//! Paced lockstep (`vehicle-sim --speed F`, PX4_SIM_SPEED_FACTOR): the flight keeps to F times
//! the wall clock, and flies bit for bit what the unpaced lockstep flies.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::io::{BufRead, BufReader};
use std::time::{Duration, Instant};

use sitl_tests::*;

/// Flies `secs` of sim time of `targets` with the heuristic at `speed` (None: as fast as
/// possible); returns the wall time from the mission start to the window's end, and the
/// `reached` lines (sim time relative to the start).
fn fly(speed: Option<&str>, targets: &std::path::Path, secs: u32) -> (Duration, Vec<String>) {
    let stack = match speed {
        Some(speed) => Stack::builder("heuristic")
            .sim_args(&["--speed", speed])
            .start(),
        None => Stack::start("heuristic", 1),
    };
    let connect = stack.connect(0);
    let window = secs.to_string();
    let mut child = spawn_script(
        "upload_mission.py",
        &upload_args(
            &connect,
            targets,
            &["--sim-seconds", &window, "--timeout", "120"],
        ),
    );
    let mut started = None;
    let mut reached = Vec::new();
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if line.starts_with("started") {
            started = Some(Instant::now());
        } else if line.starts_with("reached") {
            // `reached seq=N t=ABS (+REL)`: the time relative to the start is the trajectory's.
            let relative = line.split_once('(').map(|(_, rel)| rel.to_owned());
            reached.push(format!(
                "{} {}",
                line.split_whitespace().nth(1).unwrap(),
                relative.unwrap()
            ));
        } else if line.starts_with("window") {
            let wall = started.expect("started before the window closed").elapsed();
            let _ = child.wait();
            return (wall, reached);
        }
    }
    let _ = child.wait();
    panic!("no window line; reached {reached:?}");
}

#[test]
fn paced_lockstep_keeps_to_the_wall_clock_and_flies_the_unpaced_trajectory() {
    let dir = temp_dir("pacing");
    let targets = target_set(&dir, 101, 200);
    let (_, unpaced) = fly(None, &targets, 10);
    assert!(
        unpaced.len() >= 2,
        "the heuristic reaches targets in 10 s: {unpaced:?}"
    );

    // 10 s of sim time at 5x: 2 s of wall time at least (the pace never runs ahead), and not
    // much more (a loaded 2-core machine gets 1.5 s of slack).
    let (wall, paced) = fly(Some("5"), &targets, 10);
    assert_eq!(paced, unpaced, "the same trajectory, step for step");
    let secs = wall.as_secs_f64();
    assert!(
        (1.95..3.5).contains(&secs),
        "10 sim s at 5x took {secs:.2} s of wall time"
    );
    eprintln!(
        "speed 5: 10 sim s in {secs:.2} wall s ({:.2}x)",
        10.0 / secs
    );

    // Real-time pace, the default: 3 sim s take 3 wall s.
    let (wall, _) = fly(Some("1"), &targets, 3);
    let secs = wall.as_secs_f64();
    assert!(
        (2.95..4.5).contains(&secs),
        "3 sim s at 1x took {secs:.2} s of wall time"
    );
    eprintln!("speed 1: 3 sim s in {secs:.2} wall s ({:.2}x)", 3.0 / secs);
}
