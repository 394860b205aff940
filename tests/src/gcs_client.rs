//! A minimal GCS in Rust (the workspace's own codec) for protocol-level checks.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use crate::local_socket;

/// A minimal GCS in Rust (the workspace's own codec) for protocol-level checks.
#[derive(Debug)]
pub struct GcsClient {
    pub socket: UdpSocket,
    pub autopilot: Option<std::net::SocketAddr>,
    pub stats: sitl_link::DecodeStats,
    sequence: u8,
    /// The system commands and missions are addressed to (default 1).
    target_system: u8,
    /// With several vehicles on one socket: where each system was heard, and the one whose
    /// frames `wait_for` looks at (others are skipped).
    systems: std::collections::BTreeMap<u8, std::net::SocketAddr>,
    only_system: Option<u8>,
}

impl GcsClient {
    /// Listens on `port`, where the autopilot's GCS link sends (udpin semantics).
    pub fn listen(port: u16) -> GcsClient {
        let socket = local_socket(port);
        GcsClient {
            socket,
            autopilot: None,
            stats: Default::default(),
            sequence: 0,
            target_system: 1,
            systems: Default::default(),
            only_system: None,
        }
    }

    /// Talks first, to `peer` (udpout semantics), from a free port.
    pub fn talk_to(peer: std::net::SocketAddr) -> GcsClient {
        let mut client = Self::listen(0);
        client.autopilot = Some(peer);
        client
    }

    pub fn send(&mut self, message: &sitl_link::MavMessage) {
        let bytes = self.encode(message);
        self.send_raw(&bytes);
    }

    pub fn encode(&mut self, message: &sitl_link::MavMessage) -> Vec<u8> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mavlink::MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: self.sequence,
        };
        sitl_link::encode(mavlink::MavlinkVersion::V2, header, message)
    }

    /// `message` as the next frame of this GCS, signed by `signer` at the current time.
    pub fn encode_signed(
        &mut self,
        signer: &mut sitl_link::signing::Signer,
        message: &sitl_link::MavMessage,
    ) -> Vec<u8> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mavlink::MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: self.sequence,
        };
        let unix_secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .expect("the clock is after 1970")
            .as_secs_f64();
        signer.encode(
            header,
            message,
            sitl_link::signing::timestamp_from_unix_secs(unix_secs),
        )
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        let to = self
            .autopilot
            .expect("heard from the autopilot first (wait_for)");
        self.socket.send_to(bytes, to).expect("send");
    }

    /// Talks to system `system_id` from now on (several vehicles on one GCS socket): sends go
    /// to where it was heard, `wait_for` sees only its frames. Waits until it is heard.
    pub fn select(&mut self, system_id: u8, timeout: Duration) {
        self.only_system = None;
        let deadline = Instant::now() + timeout;
        while !self.systems.contains_key(&system_id) {
            assert!(
                Instant::now() < deadline,
                "system {system_id} not heard within {timeout:?}"
            );
            self.wait_for(Duration::from_millis(200), |_| None::<()>);
        }
        self.autopilot = self.systems.get(&system_id).copied();
        self.target_system = system_id;
        self.only_system = Some(system_id);
    }

    /// Listens to every system again (after [`GcsClient::select`]).
    pub fn select_all(&mut self) {
        self.only_system = None;
    }

    /// Like [`GcsClient::wait_for`] over every system, with the system id that matched.
    pub fn wait_for_from<T>(
        &mut self,
        timeout: Duration,
        pick: impl FnMut(&sitl_link::MavMessage) -> Option<T>,
    ) -> Option<(u8, T)> {
        self.wait_matching(timeout, None, pick)
    }

    fn wait_matching<T>(
        &mut self,
        timeout: Duration,
        only: Option<u8>,
        mut pick: impl FnMut(&sitl_link::MavMessage) -> Option<T>,
    ) -> Option<(u8, T)> {
        let deadline = Instant::now() + timeout;
        let mut buffer = [0u8; 2048];
        while Instant::now() < deadline {
            let Ok((n, from)) = self.socket.recv_from(&mut buffer) else {
                continue;
            };
            for frame in sitl_link::decode_datagram(&buffer[..n], &mut self.stats) {
                let system = frame.header.system_id as u8;
                self.systems.insert(system, from);
                if only.is_some_and(|only| only != system) {
                    continue;
                }
                self.autopilot = Some(from);
                if let Some(found) = pick(&frame.message) {
                    return Some((system, found));
                }
            }
        }
        None
    }

    /// Uploads NAV_WAYPOINTs at (north, up) in LOCAL_NED and answers the autopilot's requests
    /// until its MISSION_ACK, whose result is returned (within `timeout` per answer).
    pub fn upload_mission(
        &mut self,
        points: &[(f64, f64)],
        timeout: Duration,
    ) -> mavlink::dialects::common::MavMissionResult {
        let items: Vec<_> = points
            .iter()
            .map(|&(north_m, up_m)| waypoint_item(north_m, up_m))
            .collect();
        self.upload_items(&items, items.len() as u16, timeout)
    }

    /// Announces `count` items, answers each request with that item of `items` (its `seq` and
    /// target set here) until the MISSION_ACK, and returns its result.
    pub fn upload_items(
        &mut self,
        items: &[mavlink::dialects::common::MISSION_ITEM_INT_DATA],
        count: u16,
        timeout: Duration,
    ) -> mavlink::dialects::common::MavMissionResult {
        use mavlink::dialects::common::{MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA};
        use sitl_link::MavMessage;
        let target_system = self.target_system;
        self.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system,
            target_component: 1,
            ..Default::default()
        }));
        loop {
            let next = self
                .wait_for(timeout, |m| match m {
                    MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
                    MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
                    _ => None,
                })
                .expect("the upload is answered");
            match next {
                Ok(seq) => self.send(&MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
                    seq,
                    target_system,
                    target_component: 1,
                    ..items[usize::from(seq)].clone()
                })),
                Err(result) => return result,
            }
        }
    }

    /// Downloads the mission (MISSION_REQUEST_LIST, then MISSION_REQUEST_INT per item).
    pub fn download_mission(
        &mut self,
        timeout: Duration,
    ) -> Vec<mavlink::dialects::common::MISSION_ITEM_INT_DATA> {
        use mavlink::dialects::common::{MISSION_REQUEST_INT_DATA, MavMissionType};
        use sitl_link::MavMessage;
        let count = self.mission_count(timeout);
        (0..count)
            .map(|seq| {
                self.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                    seq,
                    target_system: self.target_system,
                    target_component: 1,
                    mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
                }));
                self.wait_for(timeout, |m| match m {
                    MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
                    _ => None,
                })
                .unwrap_or_else(|| panic!("item {seq} not sent within {timeout:?}"))
            })
            .collect()
    }

    /// MISSION_REQUEST_LIST of the mission: the MISSION_COUNT answered.
    pub fn mission_count(&mut self, timeout: Duration) -> u16 {
        use mavlink::dialects::common::{MISSION_REQUEST_LIST_DATA, MavMissionType};
        use sitl_link::MavMessage;
        self.send(&MavMessage::MISSION_REQUEST_LIST(
            MISSION_REQUEST_LIST_DATA {
                target_system: self.target_system,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            },
        ));
        self.wait_for(timeout, |m| match m {
            MavMessage::MISSION_COUNT(c) => Some(c.count),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no MISSION_COUNT within {timeout:?}"))
    }

    /// Sends COMMAND_LONG `command` with `params` and returns its COMMAND_ACK result.
    pub fn command(
        &mut self,
        command: mavlink::dialects::common::MavCmd,
        params: [f32; 7],
        timeout: Duration,
    ) -> mavlink::dialects::common::MavResult {
        use sitl_link::MavMessage;
        let [param1, param2, param3, param4, param5, param6, param7] = params;
        self.send(&MavMessage::COMMAND_LONG(
            mavlink::dialects::common::COMMAND_LONG_DATA {
                command,
                param1,
                param2,
                param3,
                param4,
                param5,
                param6,
                param7,
                target_system: self.target_system,
                target_component: 1,
                confirmation: 0,
            },
        ));
        self.wait_for(timeout, |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no COMMAND_ACK for {command:?} within {timeout:?}"))
    }

    /// The text of the first STATUSTEXT starting with `prefix`, within `timeout`.
    /// A text sent in MAVLink 2 chunks (a shared non-zero id, 50 bytes each but the last) is
    /// returned whole.
    /// The seq of the next MISSION_ITEM_REACHED.
    pub fn reached(&mut self, timeout: Duration) -> u16 {
        self.wait_for(timeout, |m| match m {
            sitl_link::MavMessage::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        })
        .expect("a waypoint reached")
    }

    pub fn statustext_starting(&mut self, prefix: &str, timeout: Duration) -> String {
        const CHUNK_BYTES: usize = 50;
        let (mut text, id) = self
            .wait_for(timeout, |m| match m {
                sitl_link::MavMessage::STATUSTEXT(s) => {
                    let text = s.text.to_str().unwrap_or("").to_owned();
                    text.starts_with(prefix).then_some((text, s.id))
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("no STATUSTEXT starting {prefix:?} within {timeout:?}"));
        let mut last_len = text.len();
        while id != 0 && last_len == CHUNK_BYTES {
            let chunk = self
                .wait_for(timeout, |m| match m {
                    sitl_link::MavMessage::STATUSTEXT(s) if s.id == id => {
                        Some(s.text.to_str().unwrap_or("").to_owned())
                    }
                    _ => None,
                })
                .unwrap_or_else(|| panic!("the rest of {text:?} within {timeout:?}"));
            last_len = chunk.len();
            text.push_str(&chunk);
        }
        text
    }

    /// The first message for which `pick` returns Some, within `timeout` (from the selected
    /// system only, after [`GcsClient::select`]).
    pub fn wait_for<T>(
        &mut self,
        timeout: Duration,
        pick: impl FnMut(&sitl_link::MavMessage) -> Option<T>,
    ) -> Option<T> {
        let only = self.only_system;
        self.wait_matching(timeout, only, pick)
            .map(|(_, found)| found)
    }
}

/// A NAV_WAYPOINT at (north, up) in LOCAL_NED, autocontinue on.
pub fn waypoint_item(north_m: f64, up_m: f64) -> mavlink::dialects::common::MISSION_ITEM_INT_DATA {
    use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavCmd, MavFrame};
    MISSION_ITEM_INT_DATA {
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        frame: MavFrame::MAV_FRAME_LOCAL_NED,
        x: sitl_link::frames::int::local_e4(north_m),
        z: -up_m as f32,
        autocontinue: 1,
        ..Default::default()
    }
}
