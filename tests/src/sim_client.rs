//! A fake autopilot on the sim link, for tests of vehicle-sim alone.

use std::net::UdpSocket;

use crate::local_socket;

/// A fake autopilot on the sim link: talks to vehicle-sim as the autopilot does (system 1,
/// component 1), for tests of the simulator alone.
#[derive(Debug)]
pub struct SimClient {
    pub socket: UdpSocket,
    sim: std::net::SocketAddr,
    sender: sitl_link::Sender,
    pub stats: sitl_link::DecodeStats,
}

impl SimClient {
    /// A client of the vehicle-sim listening on 127.0.0.1:`sim_port`, from a free port.
    pub fn new(sim_port: u16) -> SimClient {
        SimClient {
            socket: local_socket(0),
            sim: std::net::SocketAddr::from(([127, 0, 0, 1], sim_port)),
            sender: sitl_link::Sender::new(1, 1, None),
            stats: Default::default(),
        }
    }

    /// One frame of `message` from us.
    pub fn encode(&mut self, message: &sitl_link::MavMessage) -> Vec<u8> {
        self.sender.encode(message, 0.0)
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        self.socket
            .send_to(bytes, self.sim)
            .expect("send to vehicle-sim");
    }

    /// The actuator message for the state at `time_usec`.
    pub fn actuators(time_usec: u64, thrusts: vehicle_sim::Thrusts) -> sitl_link::MavMessage {
        sitl_link::actuator_message(time_usec, [thrusts.left, thrusts.right])
    }

    /// Sends `bytes` and returns the first state that comes back (time, state), within 5 s.
    pub fn exchange_raw(&mut self, bytes: &[u8]) -> (u64, vehicle_sim::State) {
        self.send_raw(bytes);
        let mut buffer = [0u8; 2048];
        for _ in 0..25 {
            let Ok((n, _)) = self.socket.recv_from(&mut buffer) else {
                continue;
            };
            for frame in sitl_link::decode_datagram(&buffer[..n], &mut self.stats) {
                if let Some((time_usec, values)) = sitl_link::parse_state(&frame.message) {
                    return (time_usec, vehicle_sim::State::from_array(values));
                }
            }
        }
        panic!("no state from vehicle-sim");
    }

    /// Sends `message` and returns the first state that comes back.
    pub fn exchange(&mut self, message: &sitl_link::MavMessage) -> (u64, vehicle_sim::State) {
        let bytes = self.encode(message);
        self.exchange_raw(&bytes)
    }
}
