//! SITL against its offline replay: a mission flown through the stack, replayed by `trainer
//! eval --start-state` from the state the autopilot logged, hit by hit and decision by decision.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::{Stack, describe, stdout, target_set, temp_dir, trainer_eval_with, window_hits_of};

/// Generated set `seed` with every coordinate at what a LOCAL_NED mission item carries, so
/// `trainer eval` chases exactly the waypoints the autopilot flies: north in whole 0.1 mm (the
/// item's int32 `x`), up as an `f32` (its `z` is a float: 0.2193 flies as 0.21930000185966492).
/// Within 2e-9 m of the set, and a sampling planner still turns that into another plan
/// seconds later (it once moved the guided expert's 9th hit two steps). The same file as
/// `download_mission.py --csv` writes once the set is uploaded (tests/tests/scripts.rs).
pub fn mission_exact_set(dir: &Path, seed: u64, count: usize) -> PathBuf {
    use sitl_link::frames::int;
    let generated = target_set(dir, seed, count);
    let text = std::fs::read_to_string(&generated).expect("read the target set");
    let mut exact = String::from("x,y\n");
    for line in text.lines().skip(1) {
        let (x, y) = line.split_once(',').expect("x,y");
        let coordinate = |v: &str| -> f64 { v.parse().expect("a coordinate") };
        let north_m = int::local_from_e4(int::local_e4(coordinate(x)));
        // Rounded as the upload script's `z = -up` is (to nearest, so the sign does not matter).
        let up_m = f64::from(coordinate(y) as f32);
        exact.push_str(&format!("{north_m},{up_m}\n"));
    }
    let path = dir.join(format!("targets-{seed}-mission.csv"));
    std::fs::write(&path, exact).expect("write the target set");
    path
}

/// The sim step of each `reached seq=N t=SECS` line of upload_mission.py.
fn reached_steps(text: &str) -> Vec<u64> {
    text.lines()
        .filter(|l| l.starts_with("reached"))
        .map(|l| {
            let t = l.split_whitespace().nth(2).expect("reached seq=N t=SECS");
            let secs: f64 = t
                .trim_start_matches("t=")
                .trim_end_matches('s')
                .parse()
                .expect("t=SECS");
            (secs * 100.0).round() as u64
        })
        .collect()
}

/// The autopilot log's `mission flown from sim time T us, state: --start-state S` line: T and
/// S.
pub fn mission_start(log: &str) -> (u64, String) {
    let line = log
        .lines()
        .find(|l| l.contains("mission flown from sim time "))
        .unwrap_or_else(|| panic!("no mission start in the autopilot's log:\n{log}"));
    let usec = line
        .split("mission flown from sim time ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no sim time in {line:?}"));
    let state = line
        .split("--start-state ")
        .nth(1)
        .unwrap_or_else(|| panic!("no state in {line:?}"))
        .trim()
        .to_owned();
    (usec, state)
}

/// Flies `policy` on generated set `seed` through SITL (lockstep), then replays the mission
/// with `trainer eval --start-state`, from the state the autopilot logged as the mission's
/// first; returns the hit steps of each as `trainer eval` counts them (0-based from the
/// mission's first step, within its first `secs`), and the upload script's output.
pub fn sitl_and_eval_hits(policy: &str, seed: u64, secs: u32) -> (Vec<u64>, Vec<u64>, String) {
    let dir = temp_dir(&format!("parity-{seed}"));
    let targets = mission_exact_set(&dir, seed, 200);
    // A second more than the time compared: the script's window opens at the start's ACK,
    // which may come a few steps before the mission's first.
    let window_secs = secs + 1;
    let window = window_secs.to_string();
    let (sitl, offline, text) = sitl_and_replay(
        policy,
        &dir,
        &targets,
        [&[], &[]],
        &["--sim-seconds", &window],
        &["--duration-secs", &secs.to_string()],
    );
    assert_eq!(
        window_hits_of(&text, window_secs),
        reached_steps(&text).len() as u64,
        "{policy}: reached lines\n{text}"
    );
    (sitl, offline, text)
}

/// The mission `targets` flown by `policy` through SITL (lockstep, vehicle-sim and the
/// autopilot with `sim_args` and `autopilot_args`) with upload_mission.py's `upload_extra`,
/// and replayed by `trainer eval --start-state` with `eval_extra`: each one's hit steps, as
/// `trainer eval` counts them (0-based from the mission's first step; SITL's within the
/// replay's length), and the upload script's output.
fn sitl_and_replay(
    policy: &str,
    dir: &Path,
    targets: &Path,
    [sim_args, autopilot_args]: [&[&str]; 2],
    upload_extra: &[&str],
    eval_extra: &[&str],
) -> (Vec<u64>, Vec<u64>, String) {
    let log = dir.join("autopilot.log");
    let mut stack = Stack::builder(policy)
        .sim_args(sim_args)
        .autopilot_args(autopilot_args)
        .log(&log)
        .trace_decisions()
        .start();
    let mut text = upload_exact(&stack, targets, upload_extra);
    // Stopped cleanly, so its log ends with its report (states overtaken, retries): what a
    // failed comparison is read with.
    stack.stop_autopilot();
    let (sitl_steps, offline_steps) = replay_mission(policy, &log, targets, &text, eval_extra);
    let log_text = std::fs::read_to_string(&log).expect("read the autopilot's log");
    if sitl_steps != offline_steps {
        let replay = std::fs::read_to_string(decisions_csv(&log)).expect("read the replay's CSV");
        text.push_str(&first_difference(&log_text, &replay));
    }
    text.push_str("autopilot log (its decisions left out):\n");
    for line in log_text.lines().filter(|l| !l.contains(DECISIONS_TARGET)) {
        text.push_str(line);
        text.push('\n');
    }
    (sitl_steps, offline_steps, text)
}

/// Uploads and flies the mission `targets` on link 0 of `stack` with upload_mission.py's
/// `upload_extra`, at the autopilot's own acceptance radius; the script's output.
pub fn upload_exact(stack: &Stack, targets: &Path, upload_extra: &[&str]) -> String {
    // Radius 0: the autopilot's own (0.1 m as an f64, the hit radius of `trainer eval`), not
    // param2's f32 of 0.1.
    let mut upload = vec!["--timeout", "200", "--radius", "0"];
    upload.extend_from_slice(upload_extra);
    let out = stack.upload(0, targets, &upload, Duration::from_secs(240));
    assert!(out.status.success(), "{}", describe(&out));
    stdout(&out)
}

/// The mission flown by `policy` (the upload script's output `text`, the autopilot's `log`)
/// replayed by `trainer eval --start-state` with `eval_extra`: the hit steps of each, as
/// `trainer eval` counts them (0-based from the mission's first step; SITL's within the
/// replay's length).
pub fn replay_mission(
    policy: &str,
    log: &Path,
    targets: &Path,
    text: &str,
    eval_extra: &[&str],
) -> (Vec<u64>, Vec<u64>) {
    let log_text = std::fs::read_to_string(log).expect("read the autopilot's log");
    let (start_usec, start_state) = mission_start(&log_text);
    let csv = decisions_csv(log);
    // The state, then (from a disturbed sim) `--disturbance-step K --start-motors L,R`.
    let mut eval = vec!["--start-state"];
    eval.extend(start_state.split_whitespace());
    eval.extend(["--decisions-csv", csv.to_str().expect("UTF-8 path")]);
    eval.extend_from_slice(eval_extra);
    let offline = trainer_eval_with(policy, targets, &eval);
    let steps = offline["steps"].as_u64().expect("steps");
    let offline_steps: Vec<u64> = offline["hit_steps"]
        .as_array()
        .expect("hit_steps")
        .iter()
        .map(|s| s.as_u64().expect("a step"))
        .collect();
    // The policy acts on the state at the start's step; a hit is seen in the state after a
    // step, which `trainer eval` numbers from 0.
    let first = start_usec / 10_000 + 1;
    let sitl_steps = reached_steps(text)
        .into_iter()
        .map(|step| {
            step.checked_sub(first)
                .unwrap_or_else(|| panic!("{policy}: a hit before the mission's start\n{text}"))
        })
        .filter(|&step| step < steps)
        .collect();
    (sitl_steps, offline_steps)
}

/// Where [`replay_mission`] has the replay write its decisions: beside the autopilot's log.
fn decisions_csv(log: &Path) -> PathBuf {
    log.with_file_name("replay-decisions.csv")
}

/// The tracing target of the autopilot's decision lines.
const DECISIONS_TARGET: &str = "autopilot::decisions: ";

/// The first decision at which a SITL flight (`log`, an autopilot log with
/// [`StackBuilder::trace_decisions`]) and its replay (`replay`, `trainer eval --decisions-csv`)
/// part, as text naming the columns that differ: a state that differs after equal decisions
/// means the sim flew something else, equal states with other thrusts that the policy decided
/// otherwise, another target that the mission moved on differently.
pub fn first_difference(log: &str, replay: &str) -> String {
    let (start_usec, _) = mission_start(log);
    let sitl: std::collections::BTreeMap<u64, &str> = log
        .lines()
        .filter_map(|l| l.split(DECISIONS_TARGET).nth(1)?.trim().split_once(','))
        .filter_map(|(time, rest)| Some((time.parse().ok()?, rest)))
        .collect();
    let columns = policy::observation::DECISION_COLUMNS;
    for line in replay.lines().skip(1) {
        let Some((step, offline)) = line.split_once(',') else {
            continue;
        };
        let step: u64 = step.parse().expect("a step number");
        let time_usec = start_usec + step * 10_000;
        let Some(&online) = sitl.get(&time_usec) else {
            return format!(
                "first difference at mission step {step} (sim time {time_usec} us): the \
                 autopilot traced no decision (the state was not answered)\n  replay {offline}\n"
            );
        };
        if online != offline {
            let differ: Vec<&str> = columns
                .iter()
                .zip(online.split(',').zip(offline.split(',')))
                .filter(|(_, (a, b))| a != b)
                .map(|(name, _)| *name)
                .collect();
            return format!(
                "first difference at mission step {step} (sim time {time_usec} us) in {}\n  \
                 columns {}\n  SITL   {online}\n  replay {offline}\n",
                differ.join(", "),
                columns.join(",")
            );
        }
    }
    "every decision the replay made, the autopilot made alike\n".to_owned()
}

/// Parity to a short mission's end: the first `count` targets of generated set `seed` flown
/// through SITL until the mission completes, and replayed by `trainer eval --start-state
/// --hold-at-last` (the autopilot holds at the last waypoint and feeds it as the end of the
/// look-ahead): every hit at the same step, the last one included. Returns the hits.
pub fn assert_sitl_parity_to_the_end(policy: &str, seed: u64, count: usize) -> usize {
    let dir = temp_dir(&format!("parity-end-{seed}"));
    let targets = mission_exact_set(&dir, seed, count);
    let (sitl_steps, offline_steps, text) = sitl_and_replay(
        policy,
        &dir,
        &targets,
        [&[], &[]],
        &[],
        // Longer than any mission it is asked for: the replay holds after its last hit.
        &["--hold-at-last", "--duration-secs", "120"],
    );
    assert!(
        text.contains("complete t="),
        "{policy}: not completed\n{text}"
    );
    assert_eq!(
        sitl_steps.len(),
        count,
        "{policy}: every waypoint reached\n{text}"
    );
    assert_eq!(
        sitl_steps, offline_steps,
        "{policy} on the first {count} of set {seed}: hit steps through SITL vs trainer eval \
         --start-state --hold-at-last\n{text}"
    );
    eprintln!(
        "{policy} on the first {count} of set {seed}: all hit at the same step through SITL and \
         trainer eval --hold-at-last"
    );
    count
}

/// Parity of one policy on generated set `seed`: the mission flown through SITL (lockstep)
/// and replayed by `trainer eval` from the state the autopilot started it from hit the same
/// targets at the same steps, every one (see tests/tests/parity.rs), over the benchmark's 120 s.
/// Returns the hits.
pub fn assert_sitl_parity(policy: &str, seed: u64) -> usize {
    assert_sitl_parity_for(policy, seed, 120)
}

/// [`assert_sitl_parity`] over the first `secs` of the mission.
pub fn assert_sitl_parity_for(policy: &str, seed: u64, secs: u32) -> usize {
    let (sitl_steps, offline_steps, text) = sitl_and_eval_hits(policy, seed, secs);
    assert_eq!(
        sitl_steps, offline_steps,
        "{policy} on set {seed}: hit steps through SITL vs trainer eval --start-state\n{text}"
    );
    assert!(!offline_steps.is_empty(), "{policy} on set {seed}: no hits");
    eprintln!(
        "{policy} on set {seed}: {} hits in {secs} s, each at the same step through SITL and trainer eval",
        offline_steps.len()
    );
    offline_steps.len()
}

/// Parity in a disturbed world: `policy` on generated set `seed` for `secs` with vehicle-sim
/// and `trainer eval` both given `--disturbances preset --disturbance-seed disturbance_seed`
/// and the autopilot `--sensors preset` (with noisy sensors, or a policy that plans in the
/// wind, its estimator runs); the replay
/// starts from the truth the sim sent with the mission's first state, joins the disturbances
/// at its step and the estimator at the autopilot's estimate. Every hit at the same step;
/// returns the hits.
pub fn assert_disturbed_sitl_parity(
    policy: &str,
    seed: u64,
    secs: u32,
    preset: &str,
    disturbance_seed: u64,
) -> usize {
    let dir = temp_dir(&format!("parity-{preset}-{seed}"));
    let targets = mission_exact_set(&dir, seed, 200);
    let disturbance_seed = disturbance_seed.to_string();
    let disturbances = [
        "--disturbances",
        preset,
        "--disturbance-seed",
        &disturbance_seed,
    ];
    let window = (secs + 1).to_string();
    let duration = secs.to_string();
    let mut eval_extra = vec!["--duration-secs", &duration];
    eval_extra.extend(disturbances);
    let (sitl_steps, offline_steps, text) = sitl_and_replay(
        policy,
        &dir,
        &targets,
        // The autopilot knows its sensors (their noise sets its estimator's).
        [&disturbances, &["--sensors", preset]],
        &["--sim-seconds", &window],
        &eval_extra,
    );
    assert!(
        text.contains("--disturbance-step"),
        "{policy} under {preset}: the autopilot logged no ground truth at the start\n{text}"
    );
    let noisy = vehicle_sim::Disturbances::preset(preset).is_some_and(|d| d.senses_noisily());
    let flown = policy::load(
        &policy::PolicySource::parse(policy),
        policy::HeuristicGains::default(),
    )
    .unwrap_or_else(|error| panic!("{policy}: {error}"));
    let reads_wind = policy::Policy::reads_wind(&flown);
    assert_eq!(
        text.contains("--start-estimate"),
        noisy || reads_wind,
        "{policy} under {preset}: the estimator runs exactly when the sensors are noisy or \
         the policy plans in the wind\n{text}"
    );
    assert_eq!(
        sitl_steps, offline_steps,
        "{policy} on set {seed} under {preset} (seed {disturbance_seed}): hit steps through \
         SITL vs trainer eval --start-state --disturbance-step\n{text}"
    );
    assert!(
        !offline_steps.is_empty(),
        "{policy} on set {seed} under {preset}: no hits"
    );
    eprintln!(
        "{policy} on set {seed} under {preset}: {} hits in {secs} s, each at the same step \
         through SITL and trainer eval",
        offline_steps.len()
    );
    offline_steps.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An autopilot log with a mission started at sim time 1 s and `decisions` traced from
    /// there (one per 10 ms step).
    fn log_with(decisions: &[&str]) -> String {
        let mut log = String::from(
            "INFO autopilot::service::autopilot: mission flown from sim time 1000000 us, \
             state: --start-state 0,0,0,0,0,0\n",
        );
        for (i, decision) in decisions.iter().enumerate() {
            let time_usec = 1_000_000 + i * 10_000;
            log.push_str(&format!("TRACE {DECISIONS_TARGET}{time_usec},{decision}\n"));
        }
        log
    }

    fn csv_with(decisions: &[&str]) -> String {
        let mut csv = format!("step,{}\n", policy::observation::DECISION_COLUMNS.join(","));
        for (i, decision) in decisions.iter().enumerate() {
            csv.push_str(&format!("{i},{decision}\n"));
        }
        csv
    }

    #[test]
    fn the_first_difference_names_its_step_and_columns() {
        let a = "0,0,0,0,0,0,0.3,0.2,0.5,0.5";
        let b = "0.001,0,0.1,0,0,0,0.3,0.2,0.6,0.4";
        let b_other_thrust = "0.001,0,0.1,0,0,0,0.3,0.2,0.6,0.41";
        let same = first_difference(&log_with(&[a, b]), &csv_with(&[a, b]));
        assert!(same.starts_with("every decision"), "{same}");
        let thrust = first_difference(&log_with(&[a, b]), &csv_with(&[a, b_other_thrust]));
        assert!(
            thrust.starts_with(
                "first difference at mission step 1 (sim time 1010000 us) in thrust_right\n"
            ),
            "{thrust}"
        );
        let missing = first_difference(&log_with(&[a]), &csv_with(&[a, b]));
        assert!(
            missing.contains("step 1") && missing.contains("no decision"),
            "{missing}"
        );
    }
}
