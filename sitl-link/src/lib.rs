//! MAVLink for the SITL stack's two services: what goes over their UDP links, without the
//! sockets (those belong to the services).
//!
//! - [`codec`]: frames on datagrams, decoded with every failure counted, and encoded.
//! - [`endpoint`]: connection strings (`udpin:HOST:PORT`, `udpout:HOST:PORT`).
//! - [`signing`]: MAVLink 2 signing: key files, signer, verifier with replay refusal.
//! - [`sender`]: one link's sending end: our ids, the sequence, the optional signer.
//! - [`sim`]: the sim link's message pair (actuators to the sim, its state back).
//! - [`frames`]: the sim plane and MAVLink's frames (NED, global, aerospace attitude), and where
//!   a mission position is on the plane.
//! - [`mission_file`]: QGroundControl plans, WPL waypoint files and the global CSV, read into
//!   the items an upload carries.
//! - `process` (feature `process`): `main_with` and `shutdown_signal` for both binaries.

pub mod codec;
pub mod endpoint;
pub mod frames;
pub mod mission_file;
#[cfg(feature = "process")]
pub mod process;
pub mod sender;
pub mod signing;
pub mod sim;

pub use codec::{DecodeStats, Frame, decode_datagram, encode};
pub use endpoint::{Endpoint, EndpointError};
pub use mavlink::dialects::common::MavMessage;
pub use sender::Sender;
pub use sim::{
    GroundTruth, actuator_message, parse_actuators, parse_ground_truth, parse_state, state_message,
    state_message_with_truth,
};
