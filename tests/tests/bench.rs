//! `sitl-bench` runs (so docs/results.md's speed commands work), and the paces it measures
//! hold: paced lockstep and real-time stepping keep to `--speed` times the wall clock. The
//! bounds are generous for a loaded 2-core machine (a pace may fall behind, never run ahead);
//! the figures themselves are the benchmark's, in docs/results.md.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::time::Duration;

use sitl_tests::*;

/// Runs `sitl-bench args` and returns its `factor F` (sim seconds per wall second).
fn factor(args: &[&str]) -> f64 {
    let child = std::process::Command::new(bin("sitl-bench"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = wait_with_timeout(child, Duration::from_secs(60));
    assert!(
        out.status.success(),
        "sitl-bench {args:?}: {}",
        describe(&out)
    );
    let text = stdout(&out);
    eprint!("{text}");
    text.lines()
        .find_map(|l| l.strip_prefix("factor "))
        .and_then(|f| f.parse().ok())
        .unwrap_or_else(|| panic!("no factor line:\n{text}"))
}

#[test]
fn real_time_stepping_keeps_to_the_wall_clock_at_1x_and_5x() {
    let at_1x = factor(&["realtime", "--secs", "2"]);
    assert!((0.8..1.02).contains(&at_1x), "--speed 1: {at_1x:.3}x");
    let at_5x = factor(&["realtime", "--secs", "2", "--speed", "5"]);
    assert!((3.5..5.1).contains(&at_5x), "--speed 5: {at_5x:.3}x");
}

#[test]
fn lockstep_benchmark_runs_paced_and_flat_out() {
    let paced = factor(&["lockstep", "--secs", "2", "--speed", "2"]);
    assert!((1.5..2.05).contains(&paced), "--speed 2: {paced:.3}x");
    // Flat out is faster than any pace a test could ask for (a debug build here).
    let flat_out = factor(&["lockstep", "--secs", "2"]);
    assert!(flat_out > 5.0, "--speed 0: {flat_out:.1}x");
}
