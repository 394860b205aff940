//! Flight policies and, around them, the autopilot service.
//!
//! - [`policy`]: the [`Policy`] trait every controller implements (observation in, two thrusts
//!   out, plus reset).
//! - [`heuristic`]: the seed's hand-written controller, the baseline of the report.
//!
//! Policies are pure: no I/O, no clocks, no globals. The same object flies in the trainer's
//! benchmark and in the autopilot service.

pub mod error;
pub mod heuristic;
pub mod policy;

pub use error::PolicyError;
pub use heuristic::{Heuristic, HeuristicGains};
pub use policy::{Observation, Policy};
