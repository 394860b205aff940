//! The shipped model-based experts: their rows of the results table exactly, and each decision within the
//! 10 ms step it must fit in. Planning is heavy in a debug build (tens of times slower), so
//! these are ignored there and run in release (`scripts/test`; by hand `cargo test --release
//! -p trainer --test experts`). The rows lower their own priority first
//! ([`in_the_background`]): minutes of planning on every core, they take what the end-to-end
//! tests beside them leave.

#![allow(
    clippy::unwrap_used,
    reason = "a panic in a test helper is a test failure"
)]

use std::path::PathBuf;

use policy::PolicySource;
use trainer::{EvalSettings, TrainerConfig};
use vehicle_sim::targets::{TargetArea, generate};

fn shipped(name: &str) -> PathBuf {
    // The manifest's folder when the test runs: a binary reused from another clone reads this one.
    PathBuf::from(
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into()),
    )
    .join("../policies")
    .join(name)
}

/// Lowers this process's priority (nice 10), so that tests run beside it, which wait on each
/// other's messages, get the CPU when they need it. The decisions' CPU time, which the budget
/// test measures, is not stretched by it.
fn in_the_background() {
    #[cfg(unix)]
    if let Err(error) = rustix::process::setpriority_process(None, 10) {
        eprintln!("priority unchanged: {error}");
    }
}

fn load(name: &str) -> Box<dyn policy::Policy> {
    policy::load(&PolicySource::File(shipped(name)), Default::default()).unwrap()
}

/// Per set 101-103: hits, thrust change per step, share of saturated commands (never off
/// screen, never diverged).
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: planning is slow in a debug build"
)]
fn shipped_experts_score_the_readme_table() {
    in_the_background();
    #[expect(
        clippy::approx_constant,
        reason = "a measured share (3,816 of 12,000 steps) that happens to read as 1/pi"
    )]
    let table = [
        (
            "expert-current.json",
            [
                (54, 0.0095, 0.2029),
                (51, 0.0095, 0.1958),
                (55, 0.0095, 0.1917),
            ],
        ),
        // The same planner flying with the current-target network (its guide).
        (
            "expert-current-guided.json",
            [
                (59, 0.00845, 0.318),
                (56, 0.00822, 0.31425),
                (59, 0.00813, 0.31896),
            ],
        ),
        (
            "expert-next.json",
            [
                (74, 0.0081, 0.1967),
                (69, 0.0076, 0.20675),
                (71, 0.0080, 0.1767),
            ],
        ),
        (
            "expert.json",
            [
                (78, 0.0081, 0.2117),
                (72, 0.0075, 0.1967),
                (77, 0.0078, 0.1925),
            ],
        ),
        // The ceiling estimate (4x the rollouts, next 8): a measurement, not a policy to fly in
        // real time (about a minute of planning per 120 s flight), but its row is pinned too.
        (
            "expert-ceiling.json",
            [
                (80, 0.0072, 0.2592),
                (74, 0.0069, 0.2583),
                (79, 0.0070, 0.2408),
            ],
        ),
    ];
    let config = TrainerConfig::default();
    std::thread::scope(|scope| {
        for (name, row) in &table {
            for (seed, (hits, change, saturated)) in (101..).zip(row) {
                let config = &config;
                scope.spawn(move || {
                    let targets = generate(seed, 200, TargetArea::default());
                    let report =
                        trainer::fly(load(name).as_mut(), &config.sim(), &targets, &config.eval);
                    assert_eq!(report.hits, *hits, "{name} on set {seed}");
                    assert_eq!(report.out_of_bounds_secs, 0.0, "{name} on set {seed}");
                    assert!(!report.diverged);
                    assert!(
                        (report.thrust_change_per_step - change).abs() < 5e-5
                            && (report.saturated_share - saturated).abs() < 5e-5,
                        "{name} on set {seed}: {report:?}"
                    );
                    assert!(
                        report.thrust_change_per_step < trainer::eval::THRUST_CHANGE_BOUND,
                        "{name} on set {seed}: {report:?}"
                    );
                });
            }
        }
    });
}

/// `trainer bench-policy`'s measurement on the shipped experts: p99 of a decision's compute
/// (the thread's CPU time) inside the 10 ms step, so the expert keeps up with real time at 1x
/// on one core of the machine that runs the tests. Wall time is not asserted: a second
/// process on a 2-core machine preempts the planner and stretches the wall time, not the CPU
/// time. Nor is the margin: it is the machine's (docs/results.md has the figures).
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: planning is slow in a debug build"
)]
fn the_expert_decides_within_its_step_budget() {
    let config = TrainerConfig::default();
    let targets = generate(101, 200, TargetArea::default());
    let settings = EvalSettings {
        duration_secs: 30.0,
        ..config.eval
    };
    for name in [
        "expert.json",
        "expert-next.json",
        "expert-current.json",
        "expert-current-guided.json",
    ] {
        let times =
            trainer::speed::time_decisions(load(name).as_mut(), &config.sim(), &targets, &settings);
        eprintln!("{name}: {times:?}");
        assert_eq!(times.budget_us, 10_000.0);
        assert!(times.cpu_p99_us < times.budget_us, "{name}: {times:?}");
        // The CPU clock measures the same calls: not above their wall time but for its own
        // reads (a system call, about 1.4 us a pair), and not absent (a zero would pass the
        // budget).
        assert!(times.cpu_mean_us > 0.0, "{name}: {times:?}");
        assert!(
            times.cpu_mean_us <= times.mean_us + 5.0,
            "{name}: {times:?}"
        );
    }
}

/// The same flight twice gives the same decisions, bit for bit (and so the same hits).
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: planning is slow in a debug build"
)]
fn the_expert_is_deterministic() {
    let config = TrainerConfig::default();
    let targets = generate(102, 200, TargetArea::default());
    let settings = EvalSettings {
        duration_secs: 20.0,
        ..config.eval
    };
    // The planner alone, and flying with a network.
    for name in ["expert.json", "expert-current-guided.json"] {
        let a = trainer::fly(load(name).as_mut(), &config.sim(), &targets, &settings);
        let b = trainer::fly(load(name).as_mut(), &config.sim(), &targets, &settings);
        assert_eq!(a.hit_steps, b.hit_steps, "{name}");
        assert_eq!(
            a.final_state.to_array().map(f64::to_bits),
            b.final_state.to_array().map(f64::to_bits),
            "{name}"
        );
    }
}
