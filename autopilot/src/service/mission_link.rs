//! The mission protocol on the GCS links: MISSION_* messages in, replies and mission changes
//! out. It owns the upload under way and which link it came on (items from another link are
//! ignored until it ends); downloads read the stored mission. Sans-IO: time is passed in.
//!
//! Plans are keyed by `mission_type`. Only the mission (0) is stored; there are no fence or
//! rally plans (the geofence is the world, set in `[geofence]`), so, as an autopilot without
//! them: their lists have 0 items, clearing them succeeds, an empty upload is accepted and any
//! other is refused `MAV_MISSION_UNSUPPORTED` with a STATUSTEXT. None of this touches the
//! mission; MISSION_CLEAR_ALL of the mission (0) or of everything (255) clears it.

#![allow(
    deprecated,
    reason = "clients still send MISSION_ITEM, MISSION_REQUEST and MISSION_SET_CURRENT"
)]

use mavlink::dialects::common::{
    MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MavMissionResult, MavMissionType, MavSeverity,
};
use sitl_link::MavMessage;
use sitl_link::frames::Home;
use vehicle_sim::World;

use super::gcs::Dest;
use crate::mission::{self, Mission, MissionRun, Peer, Upload, UploadOutput};

const MISSION: MavMissionType = MavMissionType::MAV_MISSION_TYPE_MISSION;
const ALL: MavMissionType = MavMissionType::MAV_MISSION_TYPE_ALL;

/// "Fence", "Rally", ... for messages.
fn plan_name(mission_type: MavMissionType) -> &'static str {
    match mission_type {
        MavMissionType::MAV_MISSION_TYPE_FENCE => "Fence",
        MavMissionType::MAV_MISSION_TYPE_RALLY => "Rally",
        MavMissionType::MAV_MISSION_TYPE_ALL => "All-type",
        _ => "Mission",
    }
}

/// What the mission protocol wants done.
#[derive(Debug, Clone, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "a handful per upload, consumed at once; boxing would only add allocations"
)]
pub enum MissionOutput {
    Send(Dest, MavMessage),
    Status(MavSeverity, String),
    /// An upload completed: this mission replaces the stored one.
    Commit(Mission),
    /// MISSION_CLEAR_ALL: the stored mission is deleted (already acknowledged).
    Cleared,
    /// MISSION_SET_CURRENT.
    SetCurrent(u16),
}

/// The mission protocol's state: where items are judged (home, geofence), the upload under
/// way and its link.
#[derive(Debug)]
pub struct MissionLink {
    home: Home,
    geofence: World,
    upload: Upload,
    upload_link: usize,
}

impl MissionLink {
    /// Items are placed around `home` and must lie inside `geofence`.
    pub fn new(home: Home, geofence: World) -> Self {
        Self {
            home,
            geofence,
            upload: Upload::default(),
            upload_link: 0,
        }
    }

    /// Handles `message` if it belongs to the mission protocol (`None` if it does not).
    pub fn handle(
        &mut self,
        link: usize,
        peer: Peer,
        message: &MavMessage,
        run: &MissionRun,
        now_ms: u64,
    ) -> Option<Vec<MissionOutput>> {
        Some(match message {
            MavMessage::MISSION_COUNT(count) if count.mission_type != MISSION => {
                let result = if count.count == 0 {
                    MavMissionResult::MAV_MISSION_ACCEPTED
                } else {
                    MavMissionResult::MAV_MISSION_UNSUPPORTED
                };
                let mut out = vec![MissionOutput::Send(
                    Dest::Link(link),
                    mission::typed_ack(peer, result, count.mission_type),
                )];
                if count.count > 0 {
                    out.push(MissionOutput::Status(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        format!(
                            "{} plans are not supported (the geofence is the world); mission kept",
                            plan_name(count.mission_type)
                        ),
                    ));
                }
                out
            }
            MavMessage::MISSION_COUNT(count) => {
                self.upload_link = link;
                let out = self.upload.on_count(peer, count, now_ms);
                self.outputs(out)
            }
            MavMessage::MISSION_ITEM_INT(item) => self.on_item(link, peer, item, run, now_ms),
            MavMessage::MISSION_ITEM(item) => {
                self.on_item(link, peer, &mission::item_to_int(item), run, now_ms)
            }
            MavMessage::MISSION_REQUEST_LIST(r) => {
                let count = if r.mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION {
                    run.mission.len() as u16
                } else {
                    0
                };
                vec![MissionOutput::Send(
                    Dest::Link(link),
                    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                        count,
                        target_system: peer.system_id,
                        target_component: peer.component_id,
                        mission_type: r.mission_type,
                        opaque_id: 0,
                    }),
                )]
            }
            MavMessage::MISSION_REQUEST_INT(r) => vec![download(link, peer, r.seq, true, run)],
            MavMessage::MISSION_REQUEST(r) => vec![download(link, peer, r.seq, false, run)],
            MavMessage::MISSION_CLEAR_ALL(c) => {
                let ack = MissionOutput::Send(
                    Dest::Link(link),
                    mission::typed_ack(
                        peer,
                        MavMissionResult::MAV_MISSION_ACCEPTED,
                        c.mission_type,
                    ),
                );
                if c.mission_type == MISSION || c.mission_type == ALL {
                    let text = "Mission cleared".to_owned();
                    vec![
                        ack,
                        MissionOutput::Status(MavSeverity::MAV_SEVERITY_INFO, text),
                        MissionOutput::Cleared,
                    ]
                } else {
                    // Nothing of that type is stored: clearing it succeeds and keeps the mission.
                    vec![ack]
                }
            }
            MavMessage::MISSION_SET_CURRENT(s) => vec![MissionOutput::SetCurrent(s.seq)],
            _ => return None,
        })
    }

    /// Re-requests a stalled upload's item, or gives the upload up.
    pub fn on_tick(&mut self, now_ms: u64) -> Vec<MissionOutput> {
        let out = self.upload.on_tick(now_ms);
        self.outputs(out)
    }

    fn on_item(
        &mut self,
        link: usize,
        peer: Peer,
        item: &MISSION_ITEM_INT_DATA,
        run: &MissionRun,
        now_ms: u64,
    ) -> Vec<MissionOutput> {
        if self.upload.in_progress() && self.upload_link != link {
            return Vec::new();
        }
        self.upload_link = link;
        let (home, fence) = (&self.home, &self.geofence);
        let out = self
            .upload
            .on_item(peer, item, &run.mission, home, fence, now_ms);
        self.outputs(out)
    }

    fn outputs(&self, out: Vec<UploadOutput>) -> Vec<MissionOutput> {
        out.into_iter()
            .map(|output| match output {
                UploadOutput::Send(message) => {
                    MissionOutput::Send(Dest::Link(self.upload_link), message)
                }
                UploadOutput::Status(severity, text) => MissionOutput::Status(severity, text),
                UploadOutput::Committed(mission) => MissionOutput::Commit(mission),
            })
            .collect()
    }
}

/// The stored item `seq` as MISSION_ITEM_INT (or float MISSION_ITEM), marked current if it is.
fn download(link: usize, peer: Peer, seq: u16, int: bool, run: &MissionRun) -> MissionOutput {
    let Some(stored) = run.mission.items.get(usize::from(seq)) else {
        return MissionOutput::Send(
            Dest::Link(link),
            mission::ack(peer, MavMissionResult::MAV_MISSION_INVALID_SEQUENCE),
        );
    };
    let mut item = stored.item.clone();
    item.target_system = peer.system_id;
    item.target_component = peer.component_id;
    item.current = u8::from(usize::from(seq) == run.current);
    let message = if int {
        MavMessage::MISSION_ITEM_INT(item)
    } else {
        MavMessage::MISSION_ITEM(mission::item_to_float(&item))
    };
    MissionOutput::Send(Dest::Link(link), message)
}

#[cfg(test)]
mod tests {
    use mavlink::dialects::common::{MISSION_REQUEST_INT_DATA, MISSION_REQUEST_LIST_DATA};

    use super::*;
    use crate::mission::test_support::local_item;
    use crate::mission::{UPLOAD_MAX_RETRIES, UPLOAD_RETRY_MS};

    const PEER: Peer = Peer {
        system_id: 255,
        component_id: 190,
    };

    struct Fixture {
        link: MissionLink,
        run: MissionRun,
    }

    impl Fixture {
        fn new() -> Self {
            Self {
                link: MissionLink::new(Home::default(), World::default()),
                run: MissionRun::default(),
            }
        }

        /// Handles a message as the service would, committing uploads to the run.
        fn handle(&mut self, link: usize, message: MavMessage, now_ms: u64) -> Vec<MissionOutput> {
            let out = self
                .link
                .handle(link, PEER, &message, &self.run, now_ms)
                .expect("a mission message");
            for o in &out {
                if let MissionOutput::Commit(m) = o {
                    self.run.replace(m.clone());
                }
            }
            out
        }
    }

    fn count(n: u16) -> MavMessage {
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: n,
            ..Default::default()
        })
    }

    fn item(seq: u16, north_m: f64) -> MavMessage {
        MavMessage::MISSION_ITEM_INT(local_item(seq, north_m, 0.1))
    }

    fn sent_to(out: &[MissionOutput]) -> Vec<Dest> {
        out.iter()
            .filter_map(|o| match o {
                MissionOutput::Send(dest, _) => Some(*dest),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn the_link_that_starts_an_upload_owns_it() {
        let mut f = Fixture::new();
        assert_eq!(sent_to(&f.handle(1, count(2), 0)), vec![Dest::Link(1)]);
        assert!(
            f.handle(0, item(0, 0.1), 1).is_empty(),
            "another link's item"
        );
        assert_eq!(sent_to(&f.handle(1, item(0, 0.1), 2)), vec![Dest::Link(1)]);
        let out = f.handle(1, item(1, 0.2), 3);
        assert!(
            out.iter()
                .any(|o| matches!(o, MissionOutput::Commit(m) if m.len() == 2))
        );
        // Done: any link may upload again.
        assert_eq!(sent_to(&f.handle(0, count(1), 4)), vec![Dest::Link(0)]);
    }

    #[test]
    fn a_stalled_upload_is_re_requested_then_cancelled_on_the_clock() {
        let mut f = Fixture::new();
        f.handle(0, count(2), 0);
        assert!(f.link.on_tick(UPLOAD_RETRY_MS - 1).is_empty(), "not yet");
        let mut now = 0;
        for _ in 0..UPLOAD_MAX_RETRIES {
            now += UPLOAD_RETRY_MS;
            let out = f.link.on_tick(now);
            assert!(matches!(
                out.as_slice(),
                [MissionOutput::Send(Dest::Link(0), MavMessage::MISSION_REQUEST_INT(r))] if r.seq == 0
            ));
        }
        now += UPLOAD_RETRY_MS;
        let out = f.link.on_tick(now);
        assert!(out.iter().any(|o| matches!(
            o,
            MissionOutput::Send(_, MavMessage::MISSION_ACK(a))
                if a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED
        )));
        assert!(f.link.on_tick(now + 10 * UPLOAD_RETRY_MS).is_empty());
    }

    #[test]
    fn downloads_answer_on_the_asking_link() {
        let mut f = Fixture::new();
        f.handle(0, count(1), 0);
        f.handle(0, item(0, 0.3), 1);
        let out = f.handle(
            1,
            MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA::default()),
            2,
        );
        assert!(matches!(
            out.as_slice(),
            [MissionOutput::Send(Dest::Link(1), MavMessage::MISSION_COUNT(c))] if c.count == 1
        ));
        let request = |seq| {
            MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                ..Default::default()
            })
        };
        let out = f.handle(1, request(0), 3);
        assert!(matches!(
            out.as_slice(),
            [MissionOutput::Send(Dest::Link(1), MavMessage::MISSION_ITEM_INT(i))]
                if i.current == 1 && i.target_system == 255
        ));
        let out = f.handle(1, request(5), 4);
        assert!(matches!(
            out.as_slice(),
            [MissionOutput::Send(_, MavMessage::MISSION_ACK(a))]
                if a.mavtype == MavMissionResult::MAV_MISSION_INVALID_SEQUENCE
        ));
    }

    #[test]
    fn other_messages_are_not_ours() {
        let mut link = MissionLink::new(Home::default(), World::default());
        let heartbeat = MavMessage::HEARTBEAT(Default::default());
        let run = MissionRun::default();
        assert!(link.handle(0, PEER, &heartbeat, &run, 0).is_none());
    }

    fn clear(mission_type: MavMissionType) -> MavMessage {
        MavMessage::MISSION_CLEAR_ALL(mavlink::dialects::common::MISSION_CLEAR_ALL_DATA {
            mission_type,
            ..Default::default()
        })
    }

    fn acked(out: &[MissionOutput]) -> Vec<(MavMissionResult, MavMissionType)> {
        out.iter()
            .filter_map(|o| match o {
                MissionOutput::Send(_, MavMessage::MISSION_ACK(a)) => {
                    Some((a.mavtype, a.mission_type))
                }
                _ => None,
            })
            .collect()
    }

    #[test]
    fn fence_and_rally_plans_never_touch_the_mission() {
        use MavMissionResult::{MAV_MISSION_ACCEPTED, MAV_MISSION_UNSUPPORTED};
        use MavMissionType::{MAV_MISSION_TYPE_FENCE as FENCE, MAV_MISSION_TYPE_RALLY as RALLY};
        let mut f = Fixture::new();
        f.handle(0, count(1), 0);
        f.handle(0, item(0, 0.3), 1);
        assert_eq!(f.run.mission.len(), 1);
        for plan in [FENCE, RALLY] {
            // MAVProxy's `fence clear`: acknowledged for that plan, nothing else happens.
            let out = f.handle(0, clear(plan), 2);
            assert_eq!(acked(&out), [(MAV_MISSION_ACCEPTED, plan)]);
            assert!(!out.iter().any(|o| matches!(o, MissionOutput::Cleared)));
            let empty = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                mission_type: plan,
                ..Default::default()
            });
            assert_eq!(
                acked(&f.handle(0, empty, 3)),
                [(MAV_MISSION_ACCEPTED, plan)]
            );
            let points = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count: 4,
                mission_type: plan,
                ..Default::default()
            });
            let out = f.handle(0, points, 4);
            assert_eq!(acked(&out), [(MAV_MISSION_UNSUPPORTED, plan)]);
            assert!(out.iter().any(|o| matches!(o, MissionOutput::Status(..))));
            let list = MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
                mission_type: plan,
                ..Default::default()
            });
            assert!(matches!(
                f.handle(0, list, 5).as_slice(),
                [MissionOutput::Send(_, MavMessage::MISSION_COUNT(c))] if c.count == 0 && c.mission_type == plan
            ));
        }
        assert_eq!(f.run.mission.len(), 1, "the mission is intact");
        for plan in [
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            MavMissionType::MAV_MISSION_TYPE_ALL,
        ] {
            let out = f.handle(0, clear(plan), 6);
            assert_eq!(acked(&out), [(MAV_MISSION_ACCEPTED, plan)]);
            assert!(out.iter().any(|o| matches!(o, MissionOutput::Cleared)));
        }
    }
}
