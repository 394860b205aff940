//! The upload state machine: MISSION_COUNT -> MISSION_REQUEST_INT -> MISSION_ITEM_INT ... ->
//! MISSION_ACK, with retries; a mission is committed only when its last item arrives valid.

use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MISSION_REQUEST_INT_DATA,
    MavMissionResult, MavMissionType, MavSeverity,
};
use sitl_link::MavMessage;
use sitl_link::frames::Home;
use vehicle_sim::World;

use super::{
    MAX_MISSION_ITEMS, Mission, StoredItem, UPLOAD_MAX_RETRIES, UPLOAD_RETRY_MS, interpret,
};

/// Who an upload talks to: the GCS's system and component ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer {
    pub system_id: u8,
    pub component_id: u8,
}

/// What the upload state machine wants done.
#[derive(Debug, Clone, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "a handful per upload, consumed at once; boxing would only add allocations"
)]
pub enum UploadOutput {
    /// Send this to the uploading peer.
    Send(MavMessage),
    /// Announce this on every link.
    Status(MavSeverity, String),
    /// The upload finished: this mission replaces the stored one.
    Committed(Mission),
}

#[derive(Debug, Clone)]
struct Transfer {
    peer: Peer,
    count: u16,
    items: Vec<StoredItem>,
    last_activity_ms: u64,
    retries: u32,
}

/// The MISSION_COUNT -> MISSION_REQUEST_INT -> MISSION_ITEM_INT ... -> MISSION_ACK exchange.
#[derive(Debug, Clone, Default)]
pub struct Upload {
    transfer: Option<Transfer>,
}

/// A MISSION_ACK for the mission (not fence or rally) protocol, addressed to `peer`.
pub fn ack(peer: Peer, result: MavMissionResult) -> MavMessage {
    typed_ack(peer, result, MavMissionType::MAV_MISSION_TYPE_MISSION)
}

/// A MISSION_ACK for the plan of `mission_type` (mission, fence, rally), addressed to `peer`.
pub fn typed_ack(peer: Peer, result: MavMissionResult, mission_type: MavMissionType) -> MavMessage {
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: peer.system_id,
        target_component: peer.component_id,
        mavtype: result,
        mission_type,
        opaque_id: 0,
    })
}

fn request(peer: Peer, seq: u16) -> MavMessage {
    MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
        seq,
        target_system: peer.system_id,
        target_component: peer.component_id,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    })
}

impl Upload {
    /// True while a transfer is under way.
    pub fn in_progress(&self) -> bool {
        self.transfer.is_some()
    }

    /// MISSION_COUNT: starts an upload (a new count restarts one under way).
    pub fn on_count(
        &mut self,
        peer: Peer,
        count: &MISSION_COUNT_DATA,
        now_ms: u64,
    ) -> Vec<UploadOutput> {
        if count.mission_type != MavMissionType::MAV_MISSION_TYPE_MISSION {
            return vec![UploadOutput::Send(typed_ack(
                peer,
                MavMissionResult::MAV_MISSION_UNSUPPORTED,
                count.mission_type,
            ))];
        }
        let restarted = self.transfer.take().is_some();
        let mut out = Vec::new();
        if restarted {
            out.push(UploadOutput::Status(
                MavSeverity::MAV_SEVERITY_WARNING,
                "Mission upload restarted by a new MISSION_COUNT".into(),
            ));
        }
        if count.count == 0 {
            out.push(UploadOutput::Send(ack(
                peer,
                MavMissionResult::MAV_MISSION_ACCEPTED,
            )));
            out.push(UploadOutput::Status(
                MavSeverity::MAV_SEVERITY_INFO,
                "Mission cleared (0 items)".into(),
            ));
            out.push(UploadOutput::Committed(Mission::default()));
            return out;
        }
        if count.count > MAX_MISSION_ITEMS {
            out.push(UploadOutput::Send(ack(
                peer,
                MavMissionResult::MAV_MISSION_NO_SPACE,
            )));
            out.push(UploadOutput::Status(
                MavSeverity::MAV_SEVERITY_ERROR,
                format!(
                    "Mission refused: {} items, limit {MAX_MISSION_ITEMS}",
                    count.count
                ),
            ));
            return out;
        }
        self.transfer = Some(Transfer {
            peer,
            count: count.count,
            items: Vec::with_capacity(usize::from(count.count)),
            last_activity_ms: now_ms,
            retries: 0,
        });
        out.push(UploadOutput::Send(request(peer, 0)));
        out
    }

    /// MISSION_ITEM_INT (or a float MISSION_ITEM converted with [`item_to_int`]).
    pub fn on_item(
        &mut self,
        peer: Peer,
        item: &MISSION_ITEM_INT_DATA,
        stored: &Mission,
        home: &Home,
        fence: &World,
        now_ms: u64,
    ) -> Vec<UploadOutput> {
        let Some(transfer) = self.transfer.as_mut() else {
            // The last item again after our ACK was lost: ACK again if it is what we stored.
            let repeat = stored
                .items
                .last()
                .is_some_and(|last| last.item.seq == item.seq && same_item(&last.item, item));
            return if repeat {
                vec![UploadOutput::Send(ack(
                    peer,
                    MavMissionResult::MAV_MISSION_ACCEPTED,
                ))]
            } else {
                Vec::new()
            };
        };
        if peer != transfer.peer || item.mission_type != MavMissionType::MAV_MISSION_TYPE_MISSION {
            return Vec::new();
        }
        let expected = transfer.items.len() as u16;
        if item.seq != expected {
            // A duplicate or an item out of order: ask again for the one we need.
            transfer.last_activity_ms = now_ms;
            return vec![UploadOutput::Send(request(peer, expected))];
        }
        match interpret(item, home, fence) {
            Err(refusal) => {
                self.transfer = None;
                vec![
                    UploadOutput::Send(ack(peer, refusal.result)),
                    UploadOutput::Status(
                        MavSeverity::MAV_SEVERITY_ERROR,
                        format!("Mission refused: {}", refusal.reason),
                    ),
                ]
            }
            Ok(waypoint) => {
                transfer.items.push(StoredItem {
                    item: item.clone(),
                    waypoint,
                });
                transfer.last_activity_ms = now_ms;
                transfer.retries = 0;
                if transfer.items.len() < usize::from(transfer.count) {
                    return vec![UploadOutput::Send(request(peer, expected + 1))];
                }
                let done = self.transfer.take().map(|t| t.items).unwrap_or_default();
                let waypoints = done.iter().filter(|i| i.waypoint.is_some()).count();
                vec![
                    UploadOutput::Send(ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED)),
                    UploadOutput::Status(
                        MavSeverity::MAV_SEVERITY_INFO,
                        format!(
                            "Mission accepted: {} items, {waypoints} waypoints",
                            done.len()
                        ),
                    ),
                    UploadOutput::Committed(Mission { items: done }),
                ]
            }
        }
    }

    /// Called periodically: re-requests a stalled item, and gives up after
    /// [`UPLOAD_MAX_RETRIES`] (the stored mission stays).
    pub fn on_tick(&mut self, now_ms: u64) -> Vec<UploadOutput> {
        let Some(transfer) = self.transfer.as_mut() else {
            return Vec::new();
        };
        if now_ms.saturating_sub(transfer.last_activity_ms) < UPLOAD_RETRY_MS {
            return Vec::new();
        }
        if transfer.retries >= UPLOAD_MAX_RETRIES {
            let peer = transfer.peer;
            self.transfer = None;
            return vec![
                UploadOutput::Send(ack(peer, MavMissionResult::MAV_MISSION_OPERATION_CANCELLED)),
                UploadOutput::Status(
                    MavSeverity::MAV_SEVERITY_ERROR,
                    "Mission upload timed out; previous mission kept".into(),
                ),
            ];
        }
        transfer.retries += 1;
        transfer.last_activity_ms = now_ms;
        vec![UploadOutput::Send(request(
            transfer.peer,
            transfer.items.len() as u16,
        ))]
    }
}

fn same_item(a: &MISSION_ITEM_INT_DATA, b: &MISSION_ITEM_INT_DATA) -> bool {
    a.command == b.command
        && a.frame == b.frame
        && a.x == b.x
        && a.y == b.y
        && a.z.to_bits() == b.z.to_bits()
        && a.param1.to_bits() == b.param1.to_bits()
        && a.param2.to_bits() == b.param2.to_bits()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::test_support::local_item;
    use mavlink::dialects::common::{MavCmd, MavFrame};

    fn peer() -> Peer {
        Peer {
            system_id: 255,
            component_id: 190,
        }
    }

    fn count(n: u16) -> MISSION_COUNT_DATA {
        MISSION_COUNT_DATA {
            count: n,
            ..Default::default()
        }
    }

    fn committed(out: &[UploadOutput]) -> Option<Mission> {
        out.iter().find_map(|o| match o {
            UploadOutput::Committed(m) => Some(m.clone()),
            _ => None,
        })
    }

    fn acks(out: &[UploadOutput]) -> Vec<MavMissionResult> {
        out.iter()
            .filter_map(|o| match o {
                UploadOutput::Send(MavMessage::MISSION_ACK(a)) => Some(a.mavtype),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn upload_with_duplicates_and_out_of_order_items_completes() {
        let (home, world) = (Home::default(), World::default());
        let stored = Mission::default();
        let mut upload = Upload::default();
        let out = upload.on_count(peer(), &count(3), 0);
        assert!(
            matches!(&out[0], UploadOutput::Send(MavMessage::MISSION_REQUEST_INT(r)) if r.seq == 0)
        );
        upload.on_item(peer(), &local_item(0, 0.1, 0.1), &stored, &home, &world, 1);
        // A retransmit of item 0 and an item from the future are answered with a request for 1.
        for wrong in [local_item(0, 0.1, 0.1), local_item(2, 0.3, 0.1)] {
            let out = upload.on_item(peer(), &wrong, &stored, &home, &world, 2);
            assert!(
                matches!(&out[0], UploadOutput::Send(MavMessage::MISSION_REQUEST_INT(r)) if r.seq == 1)
            );
        }
        upload.on_item(peer(), &local_item(1, 0.2, 0.1), &stored, &home, &world, 3);
        let out = upload.on_item(peer(), &local_item(2, 0.3, 0.1), &stored, &home, &world, 4);
        assert_eq!(acks(&out), vec![MavMissionResult::MAV_MISSION_ACCEPTED]);
        let mission = committed(&out).unwrap();
        assert_eq!(mission.len(), 3);
        assert!(!upload.in_progress());
        // The last item again (our ACK was lost): ACK again, nothing else.
        let again = upload.on_item(peer(), &local_item(2, 0.3, 0.1), &mission, &home, &world, 5);
        assert_eq!(acks(&again), vec![MavMissionResult::MAV_MISSION_ACCEPTED]);
        assert!(committed(&again).is_none());
    }

    /// During a transfer, items from another GCS or of another mission type are not ours:
    /// ignored, and the transfer goes on.
    #[test]
    fn items_from_another_peer_or_plan_are_ignored_mid_transfer() {
        let (home, world) = (Home::default(), World::default());
        let stored = Mission::default();
        let mut upload = Upload::default();
        upload.on_count(peer(), &count(2), 0);
        let other = Peer {
            system_id: 254,
            component_id: 190,
        };
        let fence_item = MISSION_ITEM_INT_DATA {
            mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
            ..local_item(0, 0.1, 0.1)
        };
        assert!(
            upload
                .on_item(other, &local_item(0, 0.1, 0.1), &stored, &home, &world, 1)
                .is_empty()
        );
        assert!(
            upload
                .on_item(peer(), &fence_item, &stored, &home, &world, 2)
                .is_empty()
        );
        let out = upload.on_item(peer(), &local_item(0, 0.1, 0.1), &stored, &home, &world, 3);
        assert!(
            matches!(&out[..], [UploadOutput::Send(MavMessage::MISSION_REQUEST_INT(r))] if r.seq == 1),
            "item 0 was still expected: {out:?}"
        );
    }

    /// After the upload, only the very item stored last is re-acknowledged: the same seq with
    /// any field changed is another item (a stale client), answered with nothing.
    #[test]
    fn only_the_stored_last_item_itself_is_acknowledged_again() {
        let (home, world) = (Home::default(), World::default());
        let mut upload = Upload::default();
        upload.on_count(peer(), &count(1), 0);
        let last = MISSION_ITEM_INT_DATA {
            param1: 1.0,
            param2: 0.2,
            y: 10,
            ..local_item(0, 0.3, 0.1)
        };
        let out = upload.on_item(peer(), &last, &Mission::default(), &home, &world, 1);
        let mission = committed(&out).unwrap();
        let again = |item: &MISSION_ITEM_INT_DATA| {
            acks(&Upload::default().on_item(peer(), item, &mission, &home, &world, 2))
        };
        assert_eq!(again(&last), vec![MavMissionResult::MAV_MISSION_ACCEPTED]);
        let changed = [
            MISSION_ITEM_INT_DATA {
                seq: 1,
                ..last.clone()
            },
            MISSION_ITEM_INT_DATA {
                command: MavCmd::MAV_CMD_NAV_LOITER_UNLIM,
                ..last.clone()
            },
            MISSION_ITEM_INT_DATA {
                frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                ..last.clone()
            },
            MISSION_ITEM_INT_DATA {
                x: last.x + 1,
                ..last.clone()
            },
            MISSION_ITEM_INT_DATA {
                y: last.y + 1,
                ..last.clone()
            },
            MISSION_ITEM_INT_DATA {
                z: last.z + 0.01,
                ..last.clone()
            },
            MISSION_ITEM_INT_DATA {
                param1: 2.0,
                ..last.clone()
            },
            MISSION_ITEM_INT_DATA {
                param2: 0.3,
                ..last.clone()
            },
        ];
        for (i, item) in changed.iter().enumerate() {
            assert!(again(item).is_empty(), "change {i} re-acknowledged");
        }
    }

    #[test]
    fn failed_upload_commits_nothing() {
        let (home, world) = (Home::default(), World::default());
        let mut upload = Upload::default();
        upload.on_count(peer(), &count(2), 0);
        upload.on_item(
            peer(),
            &local_item(0, 0.1, 0.1),
            &Mission::default(),
            &home,
            &world,
            1,
        );
        let out = upload.on_item(
            peer(),
            &local_item(1, 5.0, 0.1),
            &Mission::default(),
            &home,
            &world,
            2,
        );
        assert_eq!(
            acks(&out),
            vec![MavMissionResult::MAV_MISSION_INVALID_PARAM5_X]
        );
        assert!(committed(&out).is_none());
        assert!(
            out.iter()
                .any(|o| matches!(o, UploadOutput::Status(_, text) if text.contains("geofence")))
        );
        assert!(!upload.in_progress());
    }

    #[test]
    fn a_second_count_mid_transfer_restarts_and_commits_only_the_second() {
        let (home, world) = (Home::default(), World::default());
        let stored = Mission::default();
        let mut upload = Upload::default();
        upload.on_count(peer(), &count(3), 0);
        upload.on_item(peer(), &local_item(0, 0.1, 0.1), &stored, &home, &world, 1);
        let out = upload.on_count(peer(), &count(1), 2);
        assert!(
            out.iter()
                .any(|o| matches!(o, UploadOutput::Status(_, t) if t.contains("restarted")))
        );
        let out = upload.on_item(peer(), &local_item(0, -0.4, 0.2), &stored, &home, &world, 3);
        let mission = committed(&out).unwrap();
        assert_eq!(mission.len(), 1);
        assert_eq!(
            mission.items[0].item.x, -4000,
            "the second upload's item, not the first's"
        );
    }

    proptest::proptest! {
        /// Random items in random order never commit a mission that mixes uploads or holds an
        /// invalid waypoint, and never panic.
        #[test]
        fn random_traffic_commits_only_whole_valid_missions(
            events in proptest::collection::vec((0u16..6, -3.0f64..3.0, -3.0f64..3.0, proptest::bool::ANY), 0..60),
        ) {
            let (home, world) = (Home::default(), World::default());
            let mut upload = Upload::default();
            let mut stored = Mission::default();
            let mut announced = 0u16;
            for (now, (seq, x, y, is_count)) in events.into_iter().enumerate() {
                let out = if is_count {
                    announced = seq;
                    upload.on_count(peer(), &count(seq), now as u64)
                } else {
                    upload.on_item(peer(), &local_item(seq, x, y), &stored, &home, &world, now as u64)
                };
                if let Some(mission) = committed(&out) {
                    proptest::prop_assert_eq!(mission.len(), usize::from(announced));
                    for (i, item) in mission.items.iter().enumerate() {
                        proptest::prop_assert_eq!(usize::from(item.item.seq), i);
                        proptest::prop_assert!(item.waypoint.is_some_and(|w| world.contains(w.target.x_m, w.target.y_m)));
                    }
                    stored = mission;
                }
            }
        }
    }

    #[test]
    fn limits_zero_counts_and_stalls() {
        let mut upload = Upload::default();
        // The documented limit, 1000 items: one more is refused, 1000 is asked for.
        let out = upload.on_count(peer(), &count(1001), 0);
        assert_eq!(acks(&out), vec![MavMissionResult::MAV_MISSION_NO_SPACE]);
        let out = upload.on_count(peer(), &count(1000), 0);
        assert!(acks(&out).is_empty() && upload.in_progress());
        assert_eq!(MAX_MISSION_ITEMS, 1000);
        let out = upload.on_count(peer(), &count(0), 0);
        assert_eq!(committed(&out), Some(Mission::default()));
        upload.on_count(peer(), &count(2), 0);
        let mut now = 0;
        let mut requests = 0;
        // Bounded, so a retry loop that never gives up fails here instead of hanging.
        for _ in 0..20 {
            now += UPLOAD_RETRY_MS;
            let out = upload.on_tick(now);
            if !acks(&out).is_empty() {
                assert_eq!(
                    acks(&out),
                    vec![MavMissionResult::MAV_MISSION_OPERATION_CANCELLED]
                );
                break;
            }
            assert!(
                matches!(&out[..], [UploadOutput::Send(MavMessage::MISSION_REQUEST_INT(r))] if r.seq == 0),
                "{out:?}"
            );
            requests += 1;
        }
        assert_eq!(requests, 8);
        assert!(!upload.in_progress());
    }
}
