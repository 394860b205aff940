//! The `trainer` binary as a user runs it: exit codes, messages, output formats.
#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::path::PathBuf;
use std::process::{Command, Output};

fn trainer(args: &[&str]) -> Output {
    trainer_with_env(args, &[])
}

fn trainer_with_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("trainer runs")
}

/// A file in a folder of its own, removed when the guard drops; derefs to its path.
struct TempFile {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

impl std::ops::Deref for TempFile {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.path
    }
}

/// A path in a fresh folder where nothing is written.
fn missing_file(name: &str) -> TempFile {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    TempFile { _dir: dir, path }
}

fn temp_file(name: &str, contents: &str) -> TempFile {
    let file = missing_file(name);
    std::fs::write(&file.path, contents).unwrap();
    file
}

/// A shipped policy file, `policies/<name>`.
fn shipped(name: &str) -> PathBuf {
    // The manifest's folder when the test runs: a binary reused from another clone reads this one.
    std::path::PathBuf::from(
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
    )
    .join("../policies")
    .join(name)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn targets_prints_a_seeded_csv() {
    let a = trainer(&["targets", "--seed", "5", "--count", "10"]);
    assert!(a.status.success(), "{}", stderr(&a));
    let text = String::from_utf8(a.stdout).unwrap();
    let set = vehicle_sim::targets::parse_csv(&text).unwrap();
    assert_eq!(set.len(), 10);
    let b = trainer(&["targets", "--seed", "5", "--count", "10"]);
    assert_eq!(text.as_bytes(), b.stdout.as_slice(), "same seed, same set");
}

/// `trainer eval --json` of `policy` on the generated set of `seed` (200 targets).
fn eval_on_set(policy: &str, seed: u64) -> serde_json::Value {
    let set = temp_file(&format!("set-{seed}.csv"), "");
    let generated = trainer(&[
        "targets",
        "--seed",
        &seed.to_string(),
        "--count",
        "200",
        "--out",
        set.to_str().unwrap(),
    ]);
    assert!(generated.status.success(), "{}", stderr(&generated));
    let out = trainer(&[
        "eval",
        "--policy",
        policy,
        "--targets",
        set.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The results table (README, docs/results.md), exactly: hits per set, seconds off screen
/// (to the step, 0.01 s), and the thrust activity (to its four decimals). The flights are
/// deterministic, so any change to the model, the policies or the benchmark shows here.
#[test]
fn shipped_policies_score_the_readme_table() {
    let path = |name: &str| shipped(name).to_str().unwrap().to_owned();
    // Per set: hits, seconds off screen, thrust change per step, share of saturated commands.
    let table = [
        (
            "heuristic".to_owned(),
            [
                (7, 21.93, 0.0039, 0.2755),
                (6, 68.88, 0.0036, 0.2947),
                (6, 98.39, 0.0038, 0.3858),
            ],
        ),
        (
            path("qtable.json"),
            [
                (41, 0.0, 0.0070, 0.0285),
                (36, 0.0, 0.0064, 0.03525),
                (36, 0.0, 0.0064, 0.0272),
            ],
        ),
        (
            path("neural.json"),
            [
                (54, 0.0, 0.00901, 0.13088),
                (50, 0.0, 0.00929, 0.13933),
                (55, 0.0, 0.00957, 0.12496),
            ],
        ),
        // Taught by the expert (trainer train distill), then fine-tuned by the evolution
        // strategy: an MLP reading the next target.
        (
            path("distilled.json"),
            [
                (69, 0.0, 0.00635, 0.17467),
                (68, 0.0, 0.00637, 0.20596),
                (69, 0.0, 0.00637, 0.20000),
            ],
        ),
        // The same recipe reading the current target only, taught by the current-only expert.
        (
            path("distilled-current.json"),
            [
                (58, 0.0, 0.00755, 0.31279),
                (55, 0.0, 0.00729, 0.31417),
                (58, 0.0, 0.00753, 0.31121),
            ],
        ),
        // The recipe of distilled.json in slow gusts, reading the estimated wind (in still
        // air it is given none).
        (
            path("distilled-wind.json"),
            [
                (66, 0.0, 0.00653, 0.10050),
                (60, 0.0, 0.00608, 0.10633),
                (65, 0.0, 0.00623, 0.09542),
            ],
        ),
        // Exported from Python (scripts/train-ppo): an MLP policy file.
        (
            path("ppo.json"),
            [
                (48, 7.73, 0.0045, 0.0873),
                (42, 8.42, 0.0045, 0.1155),
                (44, 5.68, 0.0044, 0.0997),
            ],
        ),
    ];
    for (policy, row) in &table {
        for (seed, (hits, off_screen_secs, change, saturated)) in (101..).zip(row) {
            let report = eval_on_set(policy, seed);
            assert_eq!(report["hits"], *hits, "{policy} on set {seed}");
            let off = report["out_of_bounds_secs"].as_f64().unwrap();
            assert!(
                (off - off_screen_secs).abs() < 0.005,
                "{policy} on set {seed}: {off} s off screen"
            );
            let figure = |key: &str| report[key].as_f64().unwrap();
            assert!(
                (figure("thrust_change_per_step") - change).abs() < 5e-5
                    && (figure("saturated_share") - saturated).abs() < 5e-5,
                "{policy} on set {seed}: thrust activity {report}"
            );
            assert!(
                figure("thrust_change_per_step") < trainer::eval::THRUST_CHANGE_BOUND,
                "{policy} on set {seed}: thrust activity above the bound {report}"
            );
            assert_eq!(report["diverged"], false, "{policy} on set {seed}");
            assert_eq!(report["steps"], 12_000);
        }
    }
}

#[test]
fn eval_text_output_names_the_figures() {
    let set = temp_file("short.csv", "x,y\n0.3,0.2\n-0.2,0.1\n");
    let out = trainer(&[
        "eval",
        "--policy",
        "heuristic",
        "--targets",
        set.to_str().unwrap(),
        "--duration-secs",
        "10",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    for label in ["hits:", "out of bounds:", "mean time per hit:", "diverged:"] {
        assert!(text.contains(label), "{label} missing from\n{text}");
    }
}

/// `eval --targets A B ...`: one JSON line per set, in order, each the bytes of that set's
/// eval alone (five sets: a network's in lockstep, the heuristic's one after another); a
/// recording of one flight is refused with several sets.
#[test]
fn eval_of_several_sets_prints_each_as_alone() {
    let files: Vec<TempFile> = (0..5)
        .map(|i| {
            let x = 0.1 * f64::from(i) - 0.2;
            temp_file(
                &format!("set-{i}.csv"),
                &format!("x,y\n{x},0.2\n-0.2,0.1\n0.5,{x}\n"),
            )
        })
        .collect();
    let sets: Vec<&str> = files.iter().map(|f| f.to_str().unwrap()).collect();
    let distilled = shipped("distilled.json");
    for policy in ["heuristic", distilled.to_str().unwrap()] {
        let run = |sets: &[&str]| {
            let mut args = vec![
                "eval",
                "--policy",
                policy,
                "--duration-secs",
                "20",
                "--json",
            ];
            args.push("--targets");
            args.extend_from_slice(sets);
            let out = trainer(&args);
            assert!(out.status.success(), "{}", stderr(&out));
            String::from_utf8(out.stdout).unwrap()
        };
        let together = run(&sets);
        let alone: String = sets.iter().map(|set| run(&[set])).collect();
        assert_eq!(together, alone, "{policy}");
        assert_eq!(together.lines().count(), sets.len());
    }
    let rrd = missing_file("two.rrd");
    let refused = trainer(&[
        "eval",
        "--policy",
        "heuristic",
        "--targets",
        sets[0],
        sets[1],
        "--rerun-save",
        rrd.to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    assert!(
        stderr(&refused).contains("one --targets set"),
        "{}",
        stderr(&refused)
    );
}

/// `trainer eval --json` of `policy` on the set file `set` for `secs`, with `extra` flags.
fn eval_json(policy: &str, set: &std::path::Path, secs: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "eval",
        "--policy",
        policy,
        "--targets",
        set.to_str().unwrap(),
        "--duration-secs",
        secs,
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = trainer(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `--start-state`: rest at home is the default flight exactly, another state another flight
/// (and it is in the JSON), and a malformed one is refused with what is wrong.
#[test]
fn eval_starts_from_the_state_given() {
    let set = temp_file("short.csv", "x,y\n0.3,0.2\n-0.2,0.1\n0.1,-0.3\n");
    let eval = |extra: &[&str]| eval_json("heuristic", &set, "20", extra);
    let from_rest = eval(&[]);
    let at_home = eval(&["--start-state", "0,0,0,0,0,0"]);
    assert_eq!(from_rest["hit_steps"], at_home["hit_steps"]);
    assert_eq!(at_home["start_state"]["x_m"], 0.0);
    assert!(from_rest.get("start_state").is_none());
    let moving = eval(&["--start-state", "-0.2,0.1,0.3,-0.1,0.05,-0.2"]);
    assert_ne!(from_rest["hit_steps"], moving["hit_steps"]);
    assert_eq!(moving["start_state"]["velocity_x_mps"], 0.3);
    for (bad, expected) in [
        ("0,0,0,0,0", "5 values, expected 6"),
        ("0,0,0,0,0,x", "\"x\" is not a finite number"),
        ("0,0,NaN,0,0,0", "\"NaN\" is not a finite number"),
    ] {
        let out = trainer(&[
            "eval",
            "--policy",
            "heuristic",
            "--targets",
            set.to_str().unwrap(),
            "--start-state",
            bad,
        ]);
        assert!(!out.status.success(), "{bad} accepted");
        let message = stderr(&out);
        assert!(
            message.contains("--start-state") && message.contains(expected),
            "{bad}: {message}"
        );
    }
}

/// `--decisions-csv`: one line per step, the state acted on, the target and the thrusts, each
/// exact: the model steps each line's state with its thrusts to the next line's state bit for
/// bit, the first is the start state, and the targets change where the JSON has its hits.
#[test]
fn eval_writes_every_decision_exactly() {
    let set = temp_file("short.csv", "x,y\n0.3,0.2\n-0.2,0.1\n0.1,-0.3\n");
    let csv = missing_file("decisions.csv");
    let start = "-0.2,0.1,0.3,-0.1,0.05,-0.2";
    let report = eval_json(
        "heuristic",
        &set,
        "20",
        &[
            "--start-state",
            start,
            "--decisions-csv",
            csv.to_str().unwrap(),
        ],
    );
    let text = std::fs::read_to_string(&*csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(format!("step,{}", policy::observation::DECISION_COLUMNS.join(",")).as_str())
    );
    let rows: Vec<Vec<f64>> = lines
        .enumerate()
        .map(|(i, line)| {
            let (step, rest) = line.split_once(',').unwrap();
            assert_eq!(step, i.to_string());
            rest.split(',').map(|v| v.parse().unwrap()).collect()
        })
        .collect();
    assert_eq!(rows.len() as u64, report["steps"].as_u64().unwrap());
    let state = |row: &[f64]| vehicle_sim::State::from_array(row[..6].try_into().unwrap());
    let expected_start: Vec<f64> = start.split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(rows[0][..6], expected_start[..]);
    let model = vehicle_sim::ModelParams::default();
    let mut target_changes = Vec::new();
    for (i, pair) in rows.windows(2).enumerate() {
        let thrusts = vehicle_sim::Thrusts::new(pair[0][8], pair[0][9]);
        let next = vehicle_sim::step(&model, &state(&pair[0]), thrusts);
        assert_eq!(
            next.to_array().map(f64::to_bits),
            state(&pair[1]).to_array().map(f64::to_bits),
            "step {i}"
        );
        if pair[0][6..8] != pair[1][6..8] {
            target_changes.push(serde_json::json!(i));
        }
    }
    let hits = report["hit_steps"].as_array().unwrap();
    assert!(!hits.is_empty());
    assert_eq!(&target_changes[..], &hits[..target_changes.len()]);
}

/// `--hold-at-last`: once the set is used up the policy holds at its last target (as the
/// autopilot at a mission's last waypoint) instead of going to the origin (the seed's rule).
#[test]
fn eval_holds_at_the_last_target_when_asked() {
    let set = temp_file("hold.csv", "x,y\n0.3,0.2\n-0.2,0.1\n0.4,-0.3\n");
    let distilled = shipped("distilled.json");
    let eval = |extra: &[&str]| eval_json(distilled.to_str().unwrap(), &set, "30", extra);
    let distance_to = |report: &serde_json::Value, (x, y): (f64, f64)| {
        let state = &report["final_state"];
        let dx = state["x_m"].as_f64().unwrap() - x;
        let dy = state["y_m"].as_f64().unwrap() - y;
        (dx * dx + dy * dy).sqrt()
    };
    let to_origin = eval(&[]);
    let holding = eval(&["--hold-at-last"]);
    for report in [&to_origin, &holding] {
        assert_eq!(report["targets_exhausted"], true, "{report}");
    }
    assert!(to_origin.get("hold_at_last").is_none());
    assert_eq!(holding["hold_at_last"], true);
    assert!(distance_to(&to_origin, (0.0, 0.0)) < 0.1, "{to_origin}");
    assert!(distance_to(&holding, (0.4, -0.3)) < 0.1, "{holding}");
}

/// The shipped learned policies but PPO (which waits long on one set: docs/results.md).
const LEARNED: [&str; 5] = [
    "qtable",
    "neural",
    "distilled",
    "distilled-current",
    "distilled-wind",
];

/// The autopilot holds at home with the policy before a mission: every shipped learned policy,
/// from rest there with home its target, stays within 3 cm and under 5 cm/s over 30 s (the
/// one-point set at the origin is hit at once, then held with `--hold-at-last`). An n-step
/// Q-table trained without holds wandered 0.2-0.3 m at 0.3 m/s here.
#[test]
fn shipped_policies_hold_still_at_home() {
    let set = temp_file("home.csv", "x,y\n0.0,0.0\n");
    for name in LEARNED.iter().chain(&["ppo"]) {
        let path = shipped(&format!("{name}.json"));
        let report = eval_json(path.to_str().unwrap(), &set, "30", &["--hold-at-last"]);
        let state = &report["final_state"];
        let f = |field: &str| state[field].as_f64().unwrap();
        let offset_m = f("x_m").hypot(f("y_m"));
        let speed_mps = f("velocity_x_mps").hypot(f("velocity_y_mps"));
        assert!(offset_m < 0.03 && speed_mps < 0.05, "{name}: {report}");
    }
}

/// No shipped learned policy gets stuck at a target: on twelve sets beyond the benchmark's
/// (seeds 301-312, 120 s each) none waits more than 10 s for one (the end of the flight
/// counts as the next hit). Measured: at most 8.2 s (Q-table), 4.5 s (network), 4.2 s
/// (distilled), 3.5 s (distilled, current target only), 3.6 s (distilled in wind). The distilled network trained on uniform targets alone circled a corner
/// target for 66 s on set 303 (docs/experiments.md, "Border targets"); PPO waits 56 s on set
/// 311 and is left out (docs/results.md, PPO).
#[test]
fn shipped_learned_policies_never_wait_long_for_one_target() {
    for name in LEARNED {
        let path = shipped(&format!("{name}.json"));
        for seed in 301..=312 {
            let report = eval_on_set(path.to_str().unwrap(), seed);
            let mut ends: Vec<u64> = report["hit_steps"]
                .as_array()
                .unwrap()
                .iter()
                .map(|step| step.as_u64().unwrap())
                .collect();
            ends.push(report["steps"].as_u64().unwrap());
            let starts = std::iter::once(0).chain(ends.iter().copied());
            let longest_steps = ends.iter().zip(starts).map(|(e, s)| e - s).max().unwrap();
            assert!(
                longest_steps < 1_000,
                "{name} on set {seed}: {longest_steps} steps for one target"
            );
        }
    }
}

#[test]
fn bad_target_sets_fail_with_file_and_line() {
    let cases = [
        ("missing.csv", None, "missing.csv"),
        ("row.csv", Some("x,y\n0.1,0.2\n0.3;0.4\n"), "line 3"),
        ("nan.csv", Some("x,y\n0.1,0.2\nNaN,0.4\n"), "line 3"),
        ("empty.csv", Some("x,y\n"), "no targets"),
        ("header.csv", Some("a,b\n1,2\n"), "line 1"),
    ];
    for (name, contents, expected) in cases {
        let path = match contents {
            Some(text) => temp_file(name, text),
            None => missing_file(name),
        };
        let out = trainer(&[
            "eval",
            "--policy",
            "heuristic",
            "--targets",
            path.to_str().unwrap(),
        ]);
        assert!(!out.status.success(), "{name} accepted");
        let message = stderr(&out);
        assert!(message.contains(name), "{name}: {message}");
        assert!(message.contains(expected), "{name}: {message}");
    }
}

#[test]
fn bad_config_and_policy_fail_cleanly() {
    let config = temp_file("bad.toml", "[model]\ndt_secs = 0.0\n");
    let set = temp_file("ok.csv", "x,y\n0.1,0.1\n");
    let out = trainer(&[
        "--config",
        config.to_str().unwrap(),
        "eval",
        "--policy",
        "heuristic",
        "--targets",
        set.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let message = stderr(&out);
    assert!(
        message.contains("bad.toml") && message.contains("model.dt_secs"),
        "{message}"
    );

    let out = trainer(&[
        "eval",
        "--policy",
        "nonsense",
        "--targets",
        set.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("nonsense"));

    // Each cause is printed once: the file, then why.
    let broken = temp_file("broken.json", "{\"kind\": \"neural\"");
    let out = trainer(&[
        "eval",
        "--policy",
        broken.to_str().unwrap(),
        "--targets",
        set.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let message = stderr(&out);
    assert!(
        message.contains("broken.json: not valid JSON: EOF"),
        "{message}"
    );
    assert_eq!(message.matches("EOF while parsing").count(), 1, "{message}");
}

/// A policy file's JSON without the fields that differ between identical runs.
fn without_run_fields(path: &std::path::Path) -> serde_json::Value {
    let mut value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let provenance = value["provenance"].as_object_mut().unwrap();
    provenance.remove("training_wall_secs");
    provenance.remove("git_revision");
    value
}

#[test]
fn training_twice_with_the_same_seed_gives_the_same_policy_and_eval_flies_it() {
    let config = temp_file(
        "small.toml",
        "[qlearn]\nepisodes = 300\nepisode_steps = 2000\n[neuro]\ncandidates = 6\ngenerations = 4\nrestarts = 2\nepisode_steps = 600\nselection_flights = 1\n\
         [distill]\nhidden = [8]\nrounds = 2\nflights_per_round = 2\nflight_secs = 2.0\nepochs = 2\nselection_flights = 1\n\
         [distill.teacher]\nsamples = 8\niterations = 2\nelites = 2\nhorizon_knots = 5\nlook_ahead = 1\n\
         [distill.finetune]\ngenerations = 2\npairs = 2\nflights = 1\nflight_secs = 1.0\ncheckpoint_every = 1\n",
    );
    let set = temp_file("eval.csv", "x,y\n0.3,0.2\n-0.2,0.1\n0.1,-0.3\n");
    let work = tempfile::tempdir().unwrap();
    for algorithm in ["qlearn", "neuro", "distill"] {
        let outs: Vec<PathBuf> = (0..2)
            .map(|run| {
                let out = work.path().join(format!("{algorithm}-{run}.json"));
                let result = trainer(&[
                    "--config",
                    config.to_str().unwrap(),
                    "train",
                    algorithm,
                    "--seed",
                    "9",
                    "--out",
                    out.to_str().unwrap(),
                ]);
                assert!(result.status.success(), "{}", stderr(&result));
                assert!(
                    out.with_extension("curve.png").exists(),
                    "learning curve beside the file"
                );
                out
            })
            .collect();
        assert_eq!(
            without_run_fields(&outs[0]),
            without_run_fields(&outs[1]),
            "{algorithm}"
        );
        let provenance = &without_run_fields(&outs[0])["provenance"];
        assert_eq!(provenance["seed"], 9);
        assert_eq!(provenance["benchmark"]["sets"].as_array().unwrap().len(), 3);

        let eval = trainer(&[
            "eval",
            "--policy",
            outs[0].to_str().unwrap(),
            "--targets",
            set.to_str().unwrap(),
            "--json",
        ]);
        assert!(eval.status.success(), "{}", stderr(&eval));
        let report: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
        let kind = if algorithm == "qlearn" {
            "qtable"
        } else {
            "neural"
        };
        assert_eq!(report["policy_kind"], kind);
        assert_eq!(report["steps"], 12_000);

        // Truncated: refused with the file named.
        let text = std::fs::read_to_string(&outs[0]).unwrap();
        let broken = temp_file(&format!("{algorithm}-broken.json"), &text[..text.len() / 2]);
        let eval = trainer(&[
            "eval",
            "--policy",
            broken.to_str().unwrap(),
            "--targets",
            set.to_str().unwrap(),
        ]);
        assert!(!eval.status.success());
        assert!(stderr(&eval).contains("broken.json"), "{}", stderr(&eval));
    }
}

/// Without a terminal (here: stderr a pipe) the progress bar is hidden, and its messages are
/// `trainer::progress` events: a training run's log keeps every round's and checkpoint's line.
#[test]
fn training_without_a_terminal_logs_its_progress_when_asked() {
    let config = temp_file(
        "tiny.toml",
        "[distill]\nhidden = [8]\nrounds = 2\nflights_per_round = 1\nflight_secs = 1.0\nepochs = 1\nselection_flights = 1\n\
         [distill.teacher]\nsamples = 8\niterations = 1\nelites = 2\nhorizon_knots = 5\n\
         [distill.finetune]\ngenerations = 2\npairs = 1\nflights = 1\nflight_secs = 1.0\ncheckpoint_every = 1\n",
    );
    let out = missing_file("d.json");
    let args = [
        "--config",
        config.to_str().unwrap(),
        "train",
        "distill",
        "--out",
        out.to_str().unwrap(),
    ];
    let run = |rust_log: &str| trainer_with_env(&args, &[("RUST_LOG", rust_log)]);
    let logged = run("warn,trainer::progress=info");
    assert!(logged.status.success(), "{}", stderr(&logged));
    let text = stderr(&logged);
    let lines = |prefix: &str| {
        text.lines()
            .filter(|l| l.contains("trainer::progress") && l.contains(prefix))
            .count()
    };
    assert_eq!(lines(": round "), 2, "{text}");
    assert_eq!(lines(": ES generation "), 2, "{text}");
    assert_eq!(lines("selection hits"), 4, "{text}");
    let quiet = run("warn");
    let quiet_text = stderr(&quiet);
    assert!(quiet.status.success(), "{quiet_text}");
    assert!(!quiet_text.contains("trainer::progress"), "{quiet_text}");
}

/// `trainer ceiling`: with one branch it is `trainer eval`'s flight hit for hit; it refuses a
/// policy that is not an expert and zero branches, by name.
#[test]
fn ceiling_with_one_branch_flies_the_eval_flight_and_refuses_bad_input() {
    // The shipped next-target expert's file with a planner small enough for a debug build.
    let text = std::fs::read_to_string(shipped("expert-next.json")).unwrap();
    let mut file: serde_json::Value = serde_json::from_str(&text).unwrap();
    file["planner"]["samples"] = 16.into();
    file["planner"]["iterations"] = 2.into();
    file["planner"]["elites"] = 4.into();
    let expert = temp_file("small-expert.json", &file.to_string());
    let set = missing_file("set.csv");
    let out = trainer(&["targets", "--seed", "7", "--out", set.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));

    let secs = "6";
    let flown = eval_json(expert.to_str().unwrap(), &set, secs, &["--look-ahead", "1"]);
    let out = trainer(&[
        "ceiling",
        "--policy",
        expert.to_str().unwrap(),
        "--targets",
        set.to_str().unwrap(),
        "--duration-secs",
        secs,
        "--look-ahead",
        "1",
        "--branches",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let searched: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(flown["hits"].as_u64().unwrap() > 0, "{flown}");
    for field in [
        "hits",
        "hit_steps",
        "out_of_bounds_secs",
        "thrust_change_per_step",
    ] {
        assert_eq!(
            searched[field], flown[field],
            "{field}: {searched} vs {flown}"
        );
    }
    assert_eq!(searched["look_ahead"], 1);

    let refused = |policy: &str, branches: &str| {
        let out = trainer(&[
            "ceiling",
            "--policy",
            policy,
            "--targets",
            set.to_str().unwrap(),
            "--branches",
            branches,
        ]);
        assert!(!out.status.success());
        stderr(&out)
    };
    let neural = shipped("neural.json");
    let message = refused(neural.to_str().unwrap(), "2");
    assert!(
        message.contains("neural.json: not an expert policy file"),
        "{message}"
    );
    let message = refused(expert.to_str().unwrap(), "0");
    assert!(message.contains("branches"), "{message}");
}
