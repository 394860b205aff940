//! Flight policies and their files: pure, no I/O but reading a policy file, no async, no
//! clocks, no globals. The same object flies in the trainer's benchmark and in the autopilot.
//!
//! - [`observation`]: the [`Policy`] trait every controller implements (observation in, two
//!   thrusts out, plus reset) and the [`Observation`] it sees.
//! - [`heuristic`]: the seed's hand-written controller, the baseline of the report.
//! - [`qtable`]: the report's Q-table policy (binned state, nine controller actions).
//! - [`neural`]: the report's 8-64-2 network with its outputs fed back.
//! - [`expert`]: the model-based expert (sampling MPC on the exact model).
//! - [`mlp`]: networks of any depth and width on named [`features`] (what Python exports).
//! - [`features`]: the named observation values a network may read.
//! - [`policy_file`]: the self-describing JSON policy files.
//! - [`load`]: the one loader (`heuristic` or a file) every binary uses.
//! - [`batch`]: forward passes for many states at once (the same bits as alone) and the
//!   policies that fly many flights in lockstep with them.
//! - [`error`]: why a policy's parameters were refused.

pub mod batch;
pub mod error;
pub mod expert;
pub mod features;
pub mod heuristic;
pub mod load;
pub mod mlp;
pub mod neural;
pub mod observation;
pub mod policy_file;
pub mod qtable;

pub use batch::{BatchPolicy, EachAlone, MlpBatch, NeuralBatch};
pub use error::PolicyError;
pub use expert::{Expert, PlannerConfig};
pub use features::Feature;
pub use heuristic::{Heuristic, HeuristicGains};
pub use load::{LoadError, PolicySource, load, load_file};
pub use mlp::{Mlp, MlpPolicy, MlpTopology, OutputActivation};
pub use neural::{Network, NeuralPolicy, Topology};
pub use observation::{MAX_LOOK_AHEAD, Observation, Policy, Upcoming};
pub use policy_file::{PolicyFile, PolicyFileError, Provenance};
pub use qtable::{EdgeFence, QTablePolicy, QTableSpec};
