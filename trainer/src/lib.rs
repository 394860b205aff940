//! Offline work on the flight model: the benchmark and the learners. Pure computation on
//! `vehicle_sim::step` and the `policy` crate; no sockets, no async.
//!
//! - [`flight`]: the one flight loop (act, step, hit test, bounds; optionally on late states).
//! - [`eval`]: the report's test made reproducible: fly a policy for 120 s through a target
//!   set and count hits, seconds off screen and divergence.
//! - [`env`]: the reinforcement-learning environment of the Python package (single and vector).
//! - [`benchmark`]: the evaluation sets trained policies are scored on.
//! - [`target_file`]: target sets from files: the `x,y` CSV, or a mission file's waypoints.
//! - [`ceiling`]: the ceiling searched: the best of an expert's branched futures on a set.
//! - [`qlearn`]: Q-learning of the report's table policy.
//! - [`distill`]: behaviour cloning with DAgger from the expert into an MLP, then fine-tuning.
//! - [`neuro`]: neuroevolution of the report's network (random search or ES, rayon).
//! - [`streams`]: the layout of every RNG stream the trainer draws from.
//! - [`config`]: the trainer's TOML (`[model]`, `[world]`, `[heuristic]`, `[eval]`, ...).
//! - [`error`]: why a configuration was refused.
//! - [`speed`]: raw-speed measurement of model and policy steps, and of decisions.
//! - [`curve`]: learning-curve points and their PNG.
//! - [`progress`]: the progress-report trait the learners call.
//! - [`telemetry`]: rerun output of benchmark flights and learning curves (feature `rerun`).
//!
//! The `trainer` binary (`src/main.rs`, `src/cli/`) is the command line over these: one module
//! per subcommand, each parsing its arguments and printing its report.

pub mod benchmark;
pub mod ceiling;
pub mod config;
pub mod curve;
pub mod distill;
pub mod env;
pub mod error;
pub mod eval;
pub mod flight;
pub mod neuro;
pub mod progress;
pub mod qlearn;
pub mod speed;
pub mod streams;
pub mod target_file;
pub mod telemetry;
#[cfg(test)]
mod test_support;

pub use config::TrainerConfig;
pub use error::ConfigError;
pub use eval::{EvalSettings, FlightReport, fly};
pub use flight::{DelayLine, Flight, FlightWorld, Flights};
