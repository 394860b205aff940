//! The flight model of the report's two-propeller 2D drone, and the world it flies in.
//!
//! Everything here is pure: no I/O, no async, no globals. The trainer, the simulator service
//! and the tests all call the same [`model::step`].
//!
//! - [`model`]: vehicle state, model parameters, thrust command and the seed's integrator.
//! - [`world`]: screen bounds, the hit test and the queue of targets a flight consumes.
//! - [`targets`]: seeded target-set generation and the `x,y` CSV format.
//! - [`disturbance`]: wind, motors, sensors and vehicle randomisation, seeded, off by default.
//! - [`estimator`]: the autopilot's extended Kalman filter (state and wind) on the model.
//! - [`config`]: the TOML configuration (`[model]`, `[world]`) with the seed's defaults.
//! - `service` (feature `service`): the simulator as a MAVLink UDP service (the link itself is
//!   the `sitl-link` crate); the only module here with I/O and async.
//!
//! Frame: the sim plane, x to the right (local North in MAVLink), y up, pitch in radians with
//! positive pitch tilting the thrust towards +x. Units are metres, seconds, radians.

pub mod config;
pub mod disturbance;
pub mod estimator;
pub mod lanes;
pub mod model;
#[cfg(feature = "service")]
pub mod service;
pub mod targets;
pub mod trig;
pub mod world;

pub use config::{SimConfig, SimConfigError};
pub use disturbance::{Disturbance, Disturbances};
pub use model::{
    Drive, Kinematics, ModelParams, State, Thrusts, step, step_eight, step_in_wind, step_lanes,
    step_lanes_in_wind,
};
pub use targets::{Target, TargetSetError};
pub use world::{Band, HitTest, TargetQueue, World};
