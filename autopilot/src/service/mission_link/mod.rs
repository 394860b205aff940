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
                unstored_plan(link, peer, count.mission_type, count.count)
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
            MavMessage::MISSION_REQUEST_LIST(r) => vec![list(link, peer, r.mission_type, run)],
            MavMessage::MISSION_REQUEST_INT(r) => vec![download(link, peer, r.seq, true, run)],
            MavMessage::MISSION_REQUEST(r) => vec![download(link, peer, r.seq, false, run)],
            MavMessage::MISSION_CLEAR_ALL(c) => clear(link, peer, c.mission_type),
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

/// An upload of a plan that is not stored (fence, rally): an empty one is accepted, any
/// other refused with a STATUSTEXT; the mission is kept either way.
fn unstored_plan(
    link: usize,
    peer: Peer,
    mission_type: MavMissionType,
    count: u16,
) -> Vec<MissionOutput> {
    let result = if count == 0 {
        MavMissionResult::MAV_MISSION_ACCEPTED
    } else {
        MavMissionResult::MAV_MISSION_UNSUPPORTED
    };
    let mut out = vec![MissionOutput::Send(
        Dest::Link(link),
        mission::typed_ack(peer, result, mission_type),
    )];
    if count > 0 {
        out.push(MissionOutput::Status(
            MavSeverity::MAV_SEVERITY_WARNING,
            format!(
                "{} plans are not supported (the geofence is the world); mission kept",
                plan_name(mission_type)
            ),
        ));
    }
    out
}

/// MISSION_COUNT for a download: the stored mission's length, 0 for the other plans.
fn list(link: usize, peer: Peer, mission_type: MavMissionType, run: &MissionRun) -> MissionOutput {
    let count = if mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION {
        run.mission.len() as u16
    } else {
        0
    };
    MissionOutput::Send(
        Dest::Link(link),
        MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: peer.system_id,
            target_component: peer.component_id,
            mission_type,
            opaque_id: 0,
        }),
    )
}

/// MISSION_CLEAR_ALL: acknowledged; the mission (or all plans) cleared, another type kept.
fn clear(link: usize, peer: Peer, mission_type: MavMissionType) -> Vec<MissionOutput> {
    let ack = MissionOutput::Send(
        Dest::Link(link),
        mission::typed_ack(peer, MavMissionResult::MAV_MISSION_ACCEPTED, mission_type),
    );
    if mission_type == MISSION || mission_type == ALL {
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

/// What applying the mission link's outputs needs of the autopilot.
pub trait MissionHost {
    /// A message to a GCS link (or all).
    fn send(&mut self, dest: Dest, message: MavMessage);
    /// A STATUSTEXT (and the log).
    fn status(&mut self, severity: MavSeverity, text: &str);
    /// A completed upload replaces the stored mission.
    fn commit(&mut self, mission: Mission);
    /// MISSION_CLEAR_ALL deleted the stored mission.
    fn clear(&mut self);
    /// MISSION_SET_CURRENT: whether `seq` became the current item.
    fn set_current(&mut self, seq: u16) -> bool;
}

/// Applies `outputs`, in order, to `host`.
pub fn apply(outputs: Vec<MissionOutput>, host: &mut impl MissionHost) {
    for output in outputs {
        match output {
            MissionOutput::Send(dest, message) => host.send(dest, message),
            MissionOutput::Status(severity, text) => host.status(severity, &text),
            MissionOutput::Commit(mission) => host.commit(mission),
            MissionOutput::Cleared => host.clear(),
            MissionOutput::SetCurrent(seq) => {
                host.set_current(seq);
            }
        }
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
mod tests;
