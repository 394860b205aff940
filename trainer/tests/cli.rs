//! The `trainer` binary as a user runs it: exit codes, messages, output formats.
#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::path::PathBuf;
use std::process::{Command, Output};

fn trainer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .output()
        .expect("trainer runs")
}

fn temp_file(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("trainer-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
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

#[test]
fn eval_heuristic_scores_like_the_seed_report() {
    // The report's heuristic hit 8 targets in 120 s and flew off screen.
    let out_path = temp_file("set.csv", "");
    let generated = trainer(&[
        "targets",
        "--seed",
        "101",
        "--count",
        "200",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert!(generated.status.success(), "{}", stderr(&generated));
    let out = trainer(&[
        "eval",
        "--policy",
        "heuristic",
        "--targets",
        out_path.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let hits = report["hits"].as_u64().unwrap();
    assert!((3..=15).contains(&hits), "heuristic hit {hits}");
    assert!(
        report["out_of_bounds_secs"].as_f64().unwrap() > 0.0,
        "it leaves the screen"
    );
    assert_eq!(report["diverged"], serde_json::Value::Bool(false));
    assert_eq!(report["steps"], 12_000);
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
            None => std::env::temp_dir().join("trainer-cli-none").join(name),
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
        "[qlearn]\nepisodes = 300\nepisode_steps = 2000\n[neuro]\ncandidates = 6\ngenerations = 4\nrestarts = 2\nepisode_steps = 600\nselection_flights = 1\n",
    );
    let set = temp_file("eval.csv", "x,y\n0.3,0.2\n-0.2,0.1\n0.1,-0.3\n");
    for algorithm in ["qlearn", "neuro"] {
        let outs: Vec<PathBuf> = (0..2)
            .map(|run| {
                let out = std::env::temp_dir()
                    .join(format!("trainer-cli-{}", std::process::id()))
                    .join(format!("{algorithm}-{run}.json"));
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
