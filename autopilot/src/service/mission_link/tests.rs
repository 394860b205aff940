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

/// The documented schedule (docs/sitl.md) in its own numbers (not the constants): re-requested 8 times at 1 s
/// of silence, then cancelled.
#[test]
fn a_stalled_upload_is_re_requested_then_cancelled_on_the_clock() {
    let mut f = Fixture::new();
    f.handle(0, count(2), 0);
    assert!(f.link.on_tick(999).is_empty(), "not yet");
    for retry in 1..=8u64 {
        let now = retry * 1_000;
        assert!(f.link.on_tick(now - 1).is_empty(), "retry {retry} early");
        let out = f.link.on_tick(now);
        assert!(
            matches!(
                out.as_slice(),
                [MissionOutput::Send(Dest::Link(0), MavMessage::MISSION_REQUEST_INT(r))] if r.seq == 0
            ),
            "retry {retry}: {out:?}"
        );
    }
    let out = f.link.on_tick(9_000);
    assert!(out.iter().any(|o| matches!(
        o,
        MissionOutput::Send(_, MavMessage::MISSION_ACK(a))
            if a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED
    )));
    assert!(f.link.on_tick(20_000).is_empty());
    assert_eq!((UPLOAD_RETRY_MS, UPLOAD_MAX_RETRIES), (1_000, 8));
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
            MissionOutput::Send(_, MavMessage::MISSION_ACK(a)) => Some((a.mavtype, a.mission_type)),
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

/// Older clients upload float MISSION_ITEMs and download with MISSION_REQUEST: the items are
/// stored in the INT form and sent back as floats.
#[test]
fn float_items_upload_and_download_as_floats() {
    use mavlink::dialects::common::{MISSION_ITEM_DATA, MISSION_REQUEST_DATA, MavCmd, MavFrame};
    let mut f = Fixture::new();
    f.handle(0, count(2), 0);
    for (seq, north) in [(0u16, 0.25f32), (1, -0.5)] {
        let out = f.handle(
            0,
            MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
                seq,
                command: MavCmd::MAV_CMD_NAV_WAYPOINT,
                frame: MavFrame::MAV_FRAME_LOCAL_NED,
                x: north,
                z: -0.125,
                ..Default::default()
            }),
            1 + u64::from(seq),
        );
        assert!(!out.is_empty(), "item {seq} answered");
    }
    assert_eq!(f.run.mission.len(), 2, "committed");
    assert_eq!(f.run.mission.items[1].item.x, -5_000, "stored as INT");
    let out = f.handle(
        0,
        MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
            seq: 1,
            ..Default::default()
        }),
        5,
    );
    let [MissionOutput::Send(Dest::Link(0), MavMessage::MISSION_ITEM(item))] = out.as_slice()
    else {
        panic!("a float item: {out:?}")
    };
    assert_eq!((item.seq, item.x, item.z), (1, -0.5, -0.125));
    assert_eq!(item.frame, MavFrame::MAV_FRAME_LOCAL_NED);
}
