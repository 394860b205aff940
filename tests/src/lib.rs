//! The end-to-end test harness, one library for every test binary in `tests/tests`: the real
//! binaries on free ports ([`Stack`]), the Python scripts in the pinned venv ([`upload`],
//! [`script`]), a minimal GCS ([`GcsClient`]) and a fake autopilot for the sim link
//! ([`SimClient`]), SITL parity with `trainer eval` ([`assert_sitl_parity`]), target sets
//! ([`target_set`]) and temporary files ([`TestDir`]).
//!
//! - `paths`: binaries, the repository, policies, the venv's Python, test folders.
//! - `ports`: free ports and the tests' own sockets.
//! - `process`: child processes and their output.
//! - `stack`: vehicle-sim and the autopilot, started.
//! - `scripts`: the Python scripts and `trainer` runs, and their output parsed.
//! - `gcs_client`: [`GcsClient`].
//! - `sim_client`: [`SimClient`].
//! - `parity`: SITL against `trainer eval --start-state`.

mod gcs_client;
mod parity;
mod paths;
mod ports;
mod process;
mod scripts;
mod sim_client;
mod stack;

pub use gcs_client::*;
pub use parity::*;
pub use paths::*;
pub use ports::*;
pub use process::*;
pub use scripts::*;
pub use sim_client::*;
pub use stack::*;
