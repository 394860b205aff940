//! Offline work on the flight model: the benchmark and (later) the learners.
//!
//! - [`eval`]: the report's test made reproducible: fly a policy for 120 s through a target
//!   set and count hits, seconds off screen and divergence.
//! - [`config`]: the trainer's TOML (`[model]`, `[world]`, `[heuristic]`, `[eval]`).
//! - [`bench`]: raw-speed measurement of model and policy steps.

pub mod bench;
pub mod config;
pub mod eval;

pub use config::TrainerConfig;
pub use eval::{EvalSettings, FlightReport, fly};
