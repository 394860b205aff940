//! The gcs-scripts and the tests' own scripts in the pinned venv, `trainer` runs, and what
//! their output says.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use crate::{Stack, bin, describe, python, repo, wait_with_timeout};

/// What a rerun recording holds: rows per entity path (via tests/scripts/rrd_summary.py and
/// the pinned rerun-sdk).
pub fn recording_rows(path: &Path) -> std::collections::BTreeMap<String, u64> {
    let summary = recording_summary(path);
    summary["rows"]
        .as_object()
        .expect("rows")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap_or(0)))
        .collect()
}

/// The views of the layout a rerun recording carries: (view class, name, origin), by name.
pub fn recording_views(path: &Path) -> Vec<(String, String, String)> {
    let summary = recording_summary(path);
    let text = |view: &serde_json::Value, key: &str| view[key].as_str().unwrap_or("").to_owned();
    summary["views"]
        .as_array()
        .expect("views")
        .iter()
        .map(|view| {
            (
                text(view, "class"),
                text(view, "name"),
                text(view, "origin"),
            )
        })
        .collect()
}

fn recording_summary(path: &Path) -> serde_json::Value {
    let out = Command::new(python())
        .arg(repo().join("tests").join("scripts").join("rrd_summary.py"))
        .arg(path)
        .output()
        .expect("run rrd_summary.py");
    assert!(out.status.success(), "{}", describe(&out));
    serde_json::from_slice(&out.stdout).expect("JSON summary")
}

/// Runs a gcs-scripts script to completion (or `timeout`), returning its output.
pub fn script(name: &str, args: &[&str], timeout: Duration) -> Output {
    let child = spawn_script(name, args);
    wait_with_timeout(child, timeout)
}

/// The arguments of upload_mission.py for `csv` on `connect`, then `extra`.
pub fn upload_args<'a>(connect: &'a str, csv: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![csv.to_str().expect("a UTF-8 path"), "--connect", connect];
    args.extend_from_slice(extra);
    args
}

/// Runs upload_mission.py on `csv` against `connect` (a pymavlink connection string) with
/// `extra` arguments, to completion or `timeout`.
pub fn upload(connect: &str, csv: &Path, extra: &[&str], timeout: Duration) -> Output {
    script(
        "upload_mission.py",
        &upload_args(connect, csv, extra),
        timeout,
    )
}

/// Target set `seed` of `count` targets, made by the real `trainer targets --seed S --count N`
/// (the benchmark's sets), as a CSV in `dir`.
pub fn target_set(dir: &Path, seed: u64, count: usize) -> PathBuf {
    let path = dir.join(format!("targets-{seed}.csv"));
    let made = Command::new(bin("trainer"))
        .args([
            "targets",
            "--seed",
            &seed.to_string(),
            "--count",
            &count.to_string(),
        ])
        .arg("--out")
        .arg(&path)
        .output()
        .expect("run trainer targets");
    assert!(made.status.success(), "{}", describe(&made));
    path
}

/// `trainer eval --policy P --targets T --json`: the benchmark's report of `policy` on the set.
pub fn trainer_eval(policy: &str, targets: &Path) -> serde_json::Value {
    trainer_eval_with(policy, targets, &[])
}

/// [`trainer_eval`] with `extra` arguments.
pub fn trainer_eval_with(policy: &str, targets: &Path, extra: &[&str]) -> serde_json::Value {
    let out = Command::new(bin("trainer"))
        .args(["eval", "--policy", policy, "--json", "--targets"])
        .arg(targets)
        .args(extra)
        .output()
        .expect("run trainer eval");
    assert!(out.status.success(), "{}", describe(&out));
    serde_json::from_slice(&out.stdout).expect("trainer eval --json prints JSON")
}

/// Runs one of the tests' own scripts (`tests/scripts/NAME`) to completion (or `timeout`).
pub fn test_script(name: &str, args: &[&str], timeout: Duration) -> Output {
    let child = Command::new(python())
        .arg(repo().join("tests").join("scripts").join(name))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start python");
    wait_with_timeout(child, timeout)
}

pub fn spawn_script(name: &str, args: &[&str]) -> Child {
    Command::new(python())
        .arg(repo().join("gcs-scripts").join(name))
        .args(args)
        .current_dir(repo().join("gcs-scripts"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start python")
}

/// The `seq=` of every `reached` line, in order.
pub fn reached_seqs(text: &str) -> Vec<u32> {
    text.lines()
        .filter_map(|l| l.strip_prefix("reached seq="))
        .filter_map(|rest| rest.split_whitespace().next()?.parse().ok())
        .collect()
}

/// The count of a `window 120.00s: N reached` line (upload_mission.py --sim-seconds 120).
pub fn window_hits(text: &str) -> u64 {
    window_hits_of(text, 120)
}

/// The count of the `window SECS.00s: N reached` line of `--sim-seconds SECS`.
pub fn window_hits_of(text: &str, secs: u32) -> u64 {
    let prefix = format!("window {secs}.00s: ");
    text.lines()
        .find_map(|l| l.strip_prefix(prefix.as_str()))
        .and_then(|rest| rest.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no window line in:\n{text}"))
}

/// Writes a waypoint CSV (`x,y`).
pub fn waypoints_csv(dir: &Path, name: &str, points: &[(f64, f64)]) -> PathBuf {
    let mut text = String::from("x,y\n");
    for (x, y) in points {
        text.push_str(&format!("{x},{y}\n"));
    }
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write waypoints");
    path
}

/// Flies `targets` (a CSV) with upload_mission.py for a window of `sim_secs` of sim time and
/// returns the script's output (see [`window_hits`]).
pub fn fly_window(stack: &Stack, targets: &Path, sim_secs: u32) -> Output {
    stack.upload(
        0,
        targets,
        &["--sim-seconds", &sim_secs.to_string(), "--timeout", "200"],
        Duration::from_secs(240),
    )
}

/// Writes the seed's heuristic as a policy file at `path` (a watched file to swap others onto).
pub fn write_heuristic_policy(path: &Path) {
    std::fs::write(
        path,
        r#"{"kind": "heuristic", "format_version": 1, "gains": {"ky": 1.0, "kx": 0.5, "abs_pitch_delta": 0.1, "abs_thrust_delta": 0.3}}"#,
    )
    .expect("write the heuristic policy file");
}
