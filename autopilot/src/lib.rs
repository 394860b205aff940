//! Flight policies and, around them, the autopilot service.
//!
//! - [`policy`]: the [`Policy`] trait every controller implements (observation in, two thrusts
//!   out, plus reset).
//! - [`heuristic`]: the seed's hand-written controller, the baseline of the report.
//! - [`qtable`]: the report's Q-table policy (binned state, nine controller actions).
//! - [`neural`]: the report's 8-64-2 sigmoid network with its outputs fed back.
//! - [`policy_file`]: the self-describing JSON policy files and loading them.
//! - [`frames`]: the sim plane and MAVLink's frames (home, north offsets).
//! - [`mission`]: mission items in the plane, the upload state machine, the mission run.
//! - `rerun_log` (feature `rerun`): flight telemetry to a rerun recording or viewer.
//! - `service` (feature `service`): the autopilot as a MAVLink UDP service, the only module
//!   with I/O and async.
//!
//! Policies are pure: no I/O, no clocks, no globals. The same object flies in the trainer's
//! benchmark and in the autopilot service.

pub mod error;
pub mod frames;
pub mod heuristic;
pub mod mission;
pub mod neural;
pub mod policy;
pub mod policy_file;
pub mod qtable;
#[cfg(feature = "rerun")]
pub mod rerun_log;
#[cfg(feature = "service")]
pub mod service;

pub use error::PolicyError;
pub use heuristic::{Heuristic, HeuristicGains};
pub use neural::{Network, NeuralPolicy, Topology};
pub use policy::{Observation, Policy};
pub use policy_file::{PolicyFile, PolicyFileError, Provenance};
pub use qtable::{QTablePolicy, QTableSpec};
