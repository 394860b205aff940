//! Offline work on the flight model: the benchmark and the learners.
//!
//! - [`eval`]: the report's test made reproducible: fly a policy for 120 s through a target
//!   set and count hits, seconds off screen and divergence.
//! - [`config`]: the trainer's TOML (`[model]`, `[world]`, `[heuristic]`, `[eval]`).
//! - [`bench`]: raw-speed measurement of model and policy steps.
//! - [`benchmark`]: the evaluation sets trained policies are scored on.
//! - [`qlearn`]: Q-learning of the report's table policy.
//! - [`neuro`]: neuroevolution (random search) of the report's network.
//! - [`curve`]: learning-curve points and their PNG.
//! - [`progress`]: the progress-report trait the learners call.
//! - [`telemetry`]: rerun output of benchmark flights and learning curves.

pub mod bench;
pub mod benchmark;
pub mod config;
pub mod curve;
pub mod eval;
pub mod neuro;
pub mod progress;
pub mod qlearn;
pub mod telemetry;

pub use config::TrainerConfig;
pub use eval::{EvalSettings, FlightReport, fly};
