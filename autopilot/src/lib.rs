//! The autopilot service: flies a policy (the `policy` crate) on the sim link and serves GCS
//! links, PX4-SITL style.
//!
//! - [`mission`]: mission items in the plane ([`mission::item`]), the upload state machine
//!   ([`mission::upload`]), the mission run ([`mission::run`]). Pure.
//! - [`service`]: the autopilot on UDP, in PX4's parts (commander, mission link, telemetry,
//!   GCS links, policy watch, recorder), each sans-IO with the clock passed in; only
//!   `service::run` does I/O.
//! - [`tlog`]: the GCS links' traffic as a MAVLink telemetry log (`--tlog`), as MAVProxy and
//!   QGroundControl write it.
//! - [`ulog`]: the flight as a ULog (`--ulog`), PX4's log format, with PX4's topic names.

pub mod mission;
pub mod service;
pub mod tlog;
pub mod ulog;
