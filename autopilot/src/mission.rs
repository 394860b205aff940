//! Missions: what an uploaded item means in the sim plane, the upload state machine, and the
//! run of a mission (current item, hits, holds). Pure: messages in, messages out, time passed
//! in; the service owns sockets and clocks.
//!
//! Decisions (see the README's MAVLink section):
//! - `NAV_WAYPOINT` items are flown; every other command is stored, downloaded as uploaded, and
//!   skipped when reached (no MISSION_ITEM_REACHED for it).
//! - Frames 1 (`LOCAL_NED`, INT x/y = metres x 1e4), 3 and 6 (global, relative altitude) are
//!   accepted; a point more than `PLANE_TOLERANCE_M` east of the plane, or outside the geofence,
//!   is refused with a specific MISSION_ACK and a reason.
//! - An upload is committed only when its last item arrives valid; until then (and after any
//!   failure) the stored mission is the old one.

#![allow(
    deprecated,
    reason = "MISSION_ITEM, MISSION_REQUEST and frame 6 are deprecated but real clients send them"
)]

use mavlink::dialects::common::{
    MISSION_ACK_DATA, MISSION_COUNT_DATA, MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA,
    MISSION_REQUEST_INT_DATA, MavCmd, MavFrame, MavMissionResult, MavMissionType, MavSeverity,
};
use vehicle_sim::link::MavMessage;
use vehicle_sim::{State, Target, World};

use crate::frames::Home;

/// Largest mission accepted, items. Larger uploads are refused with `MAV_MISSION_NO_SPACE`.
pub const MAX_MISSION_ITEMS: u16 = 1000;
/// Acceptance radius when NAV_WAYPOINT's param2 is 0 or NaN, m (the seed's target size).
pub const DEFAULT_ACCEPTANCE_RADIUS_M: f64 = 0.1;
/// How far east of the plane a point may be and still count as on it, m.
pub const PLANE_TOLERANCE_M: f64 = 0.05;
/// Silence after which an upload re-requests its item, ms.
pub const UPLOAD_RETRY_MS: u64 = 1_000;
/// Re-requests before an upload is given up (the old mission stays).
pub const UPLOAD_MAX_RETRIES: u32 = 8;

/// A flyable mission item in the sim plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    pub target: Target,
    pub acceptance_radius_m: f64,
    pub hold_secs: f64,
}

/// Why an item was refused: the MISSION_ACK result and a sentence for STATUSTEXT.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub result: MavMissionResult,
    pub reason: String,
}

/// What one stored item is: as uploaded (for download) and as flown.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredItem {
    pub item: MISSION_ITEM_INT_DATA,
    /// `None` for commands that are stored and skipped.
    pub waypoint: Option<Waypoint>,
}

/// A complete, validated mission.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mission {
    pub items: Vec<StoredItem>,
}

impl Mission {
    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// Interprets one item (already in INT form) for `home` and `fence`.
pub fn interpret(
    item: &MISSION_ITEM_INT_DATA,
    home: &Home,
    fence: &World,
) -> Result<Option<Waypoint>, Refusal> {
    if item.command != MavCmd::MAV_CMD_NAV_WAYPOINT {
        return Ok(None);
    }
    let refuse = |result, reason: String| Refusal { result, reason };
    let (north_m, east_m, up_m) = match item.frame {
        MavFrame::MAV_FRAME_LOCAL_NED => (
            f64::from(item.x) / 1e4,
            f64::from(item.y) / 1e4,
            -f64::from(item.z),
        ),
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => (
            home.north_m(f64::from(item.x) / 1e7),
            home.east_m(f64::from(item.y) / 1e7),
            f64::from(item.z),
        ),
        other => {
            return Err(refuse(
                MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
                format!(
                    "item {}: frame {other:?} unsupported (use 1, 3 or 6)",
                    item.seq
                ),
            ));
        }
    };
    if !up_m.is_finite() {
        return Err(refuse(
            MavMissionResult::MAV_MISSION_INVALID_PARAM7,
            format!("item {}: altitude is not a number", item.seq),
        ));
    }
    if east_m.abs() > PLANE_TOLERANCE_M {
        return Err(refuse(
            MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y,
            format!("item {}: {east_m:.2} m east, off the 2D plane", item.seq),
        ));
    }
    if !(fence.x_min_m..=fence.x_max_m).contains(&north_m) {
        return Err(refuse(
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X,
            format!(
                "item {}: {north_m:.2} m north, outside geofence [{}, {}]",
                item.seq, fence.x_min_m, fence.x_max_m
            ),
        ));
    }
    if !(fence.y_min_m..=fence.y_max_m).contains(&up_m) {
        return Err(refuse(
            MavMissionResult::MAV_MISSION_INVALID_PARAM7,
            format!(
                "item {}: altitude {up_m:.2} m outside geofence [{}, {}]",
                item.seq, fence.y_min_m, fence.y_max_m
            ),
        ));
    }
    let radius = f64::from(item.param2);
    let hold = f64::from(item.param1);
    Ok(Some(Waypoint {
        target: Target::new(north_m, up_m),
        acceptance_radius_m: if radius.is_finite() && radius > 0.0 {
            radius
        } else {
            DEFAULT_ACCEPTANCE_RADIUS_M
        },
        hold_secs: if hold.is_finite() && hold > 0.0 {
            hold
        } else {
            0.0
        },
    }))
}

/// A float MISSION_ITEM in the INT form (global frames: degrees x 1e7; local: metres x 1e4).
pub fn item_to_int(item: &MISSION_ITEM_DATA) -> MISSION_ITEM_INT_DATA {
    let scale = match item.frame {
        MavFrame::MAV_FRAME_LOCAL_NED => 1e4,
        _ => 1e7,
    };
    // `as` saturates, and NaN becomes 0: a garbage coordinate stays a refusable number.
    let to_int = |v: f32| (f64::from(v) * scale).round() as i32;
    MISSION_ITEM_INT_DATA {
        param1: item.param1,
        param2: item.param2,
        param3: item.param3,
        param4: item.param4,
        x: to_int(item.x),
        y: to_int(item.y),
        z: item.z,
        seq: item.seq,
        command: item.command,
        target_system: item.target_system,
        target_component: item.target_component,
        frame: match item.frame {
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            other => other,
        },
        current: item.current,
        autocontinue: item.autocontinue,
        mission_type: item.mission_type,
    }
}

/// The float form of a stored item, for clients that download with MISSION_REQUEST.
pub fn item_to_float(item: &MISSION_ITEM_INT_DATA) -> MISSION_ITEM_DATA {
    let (scale, frame) = match item.frame {
        MavFrame::MAV_FRAME_LOCAL_NED => (1e4, MavFrame::MAV_FRAME_LOCAL_NED),
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            (1e7, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT)
        }
        other => (1e7, other),
    };
    MISSION_ITEM_DATA {
        param1: item.param1,
        param2: item.param2,
        param3: item.param3,
        param4: item.param4,
        x: (f64::from(item.x) / scale) as f32,
        y: (f64::from(item.y) / scale) as f32,
        z: item.z,
        seq: item.seq,
        command: item.command,
        target_system: item.target_system,
        target_component: item.target_component,
        frame,
        current: item.current,
        autocontinue: item.autocontinue,
        mission_type: item.mission_type,
    }
}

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
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: peer.system_id,
        target_component: peer.component_id,
        mavtype: result,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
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
            return vec![UploadOutput::Send(MavMessage::MISSION_ACK(
                MISSION_ACK_DATA {
                    mission_type: count.mission_type,
                    ..match ack(peer, MavMissionResult::MAV_MISSION_UNSUPPORTED) {
                        MavMessage::MISSION_ACK(a) => a,
                        _ => unreachable!("ack builds a MISSION_ACK"),
                    }
                },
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

/// Where a mission run stands (MAVLink's MISSION_STATE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    NoMission,
    NotStarted,
    Active,
    Paused,
    Complete,
}

/// What happened during a step of a mission run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEvent {
    /// A waypoint was reached (MISSION_ITEM_REACHED seq).
    Reached(u16),
    /// The current item changed (MISSION_CURRENT seq).
    Current(u16),
    /// The last item was done.
    Complete,
}

/// The run of the stored mission: which item is current, holds, and what to aim at.
#[derive(Debug, Clone)]
pub struct MissionRun {
    pub mission: Mission,
    pub current: usize,
    pub state: RunState,
    hold_until_secs: Option<f64>,
}

impl Default for MissionRun {
    fn default() -> Self {
        Self {
            mission: Mission::default(),
            current: 0,
            state: RunState::NoMission,
            hold_until_secs: None,
        }
    }
}

impl MissionRun {
    /// Replaces the mission. A running mission keeps running, from the new mission's first item.
    pub fn replace(&mut self, mission: Mission) {
        let was_running = self.state == RunState::Active;
        self.mission = mission;
        self.current = 0;
        self.hold_until_secs = None;
        self.state = match (self.mission.is_empty(), was_running) {
            (true, _) => RunState::NoMission,
            (false, true) => RunState::Active,
            (false, false) => RunState::NotStarted,
        };
    }

    /// Starts (or resumes) the mission at `first`. Returns false when there is nothing to fly.
    pub fn start(&mut self, first: Option<usize>) -> bool {
        if self.mission.is_empty() {
            return false;
        }
        if let Some(first) = first.filter(|&f| f < self.mission.len()) {
            self.current = first;
            self.hold_until_secs = None;
        }
        if self.state == RunState::Complete && first.is_none() {
            self.current = 0;
        }
        self.state = RunState::Active;
        true
    }

    /// Holds position (AUTO.LOITER, POSCTL): the run pauses where it is.
    pub fn pause(&mut self) {
        if self.state == RunState::Active {
            self.state = RunState::Paused;
        }
    }

    /// Sets the current item; false when out of range.
    pub fn set_current(&mut self, seq: usize) -> bool {
        if seq >= self.mission.len() {
            return false;
        }
        self.current = seq;
        self.hold_until_secs = None;
        if self.state == RunState::Complete {
            self.state = RunState::NotStarted;
        }
        true
    }

    /// The waypoint that `current` stands for: the current item if it flies, else the last
    /// flyable item before it.
    fn waypoint_at_or_before(&self, index: usize) -> Option<Waypoint> {
        self.mission.items[..=index.min(self.mission.len().saturating_sub(1))]
            .iter()
            .rev()
            .find_map(|i| i.waypoint)
    }

    /// The point to fly to: the current waypoint while active; where the run stands while
    /// paused or complete (hold there); home without a mission or before it starts.
    pub fn target(&self, hold_point: Target) -> Target {
        match self.state {
            RunState::NoMission | RunState::NotStarted => Target::ORIGIN,
            RunState::Active | RunState::Complete => self
                .waypoint_at_or_before(self.current)
                .map_or(hold_point, |w| w.target),
            RunState::Paused => hold_point,
        }
    }

    /// Advances the run after a model step: skips non-waypoint items, tests the hit (distance
    /// strictly below the acceptance radius, like the seed), waits out holds.
    pub fn update(&mut self, state: &State, time_secs: f64) -> Vec<RunEvent> {
        let mut events = Vec::new();
        while self.state == RunState::Active {
            let Some(item) = self.mission.items.get(self.current) else {
                self.state = RunState::Complete;
                self.current = self.mission.len().saturating_sub(1);
                events.push(RunEvent::Complete);
                break;
            };
            let Some(waypoint) = item.waypoint else {
                self.advance(&mut events);
                continue;
            };
            if let Some(until) = self.hold_until_secs {
                if time_secs + 1e-9 >= until {
                    self.hold_until_secs = None;
                    self.advance(&mut events);
                    continue;
                }
                break;
            }
            if World::is_within(state, waypoint.target, waypoint.acceptance_radius_m) {
                events.push(RunEvent::Reached(item.item.seq));
                if waypoint.hold_secs > 0.0 {
                    self.hold_until_secs = Some(time_secs + waypoint.hold_secs);
                    break;
                }
                self.advance(&mut events);
                // The seed consumes one target per step; so does the mission.
                break;
            }
            break;
        }
        events
    }

    fn advance(&mut self, events: &mut Vec<RunEvent>) {
        if self.current + 1 >= self.mission.len() {
            self.state = RunState::Complete;
            events.push(RunEvent::Complete);
        } else {
            self.current += 1;
            events.push(RunEvent::Current(self.current as u16));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn local_item(seq: u16, north_m: f64, up_m: f64) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            seq,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_LOCAL_NED,
            x: (north_m * 1e4).round() as i32,
            y: 0,
            z: -up_m as f32,
            ..Default::default()
        }
    }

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
    fn frames_map_onto_the_plane() {
        let home = Home::default();
        let world = World::default();
        let w = interpret(&local_item(0, 0.3, 0.2), &home, &world)
            .unwrap()
            .unwrap();
        assert!((w.target.x_m - 0.3).abs() < 1e-6 && (w.target.y_m - 0.2).abs() < 1e-6);
        assert_eq!(w.acceptance_radius_m, 0.1);
        let global = MISSION_ITEM_INT_DATA {
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            x: (home.latitude_deg_at(-0.4) * 1e7).round() as i32,
            y: (home.longitude_deg * 1e7).round() as i32,
            z: -0.25,
            param2: 0.2,
            ..local_item(1, 0.0, 0.0)
        };
        let w = interpret(&global, &home, &world).unwrap().unwrap();
        assert!((w.target.x_m + 0.4).abs() < 0.012, "{w:?}");
        assert_eq!(w.target.y_m, -0.25);
        assert!((w.acceptance_radius_m - 0.2).abs() < 1e-7);
    }

    #[test]
    fn off_plane_and_outside_fence_are_refused_specifically() {
        let home = Home::default();
        let world = World::default();
        let east = MISSION_ITEM_INT_DATA {
            y: 2_000,
            ..local_item(0, 0.1, 0.1)
        };
        assert_eq!(
            interpret(&east, &home, &world).unwrap_err().result,
            MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y
        );
        assert_eq!(
            interpret(&local_item(0, 2.0, 0.1), &home, &world)
                .unwrap_err()
                .result,
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X
        );
        assert_eq!(
            interpret(&local_item(0, 0.1, 0.9), &home, &world)
                .unwrap_err()
                .result,
            MavMissionResult::MAV_MISSION_INVALID_PARAM7
        );
        let frame = MISSION_ITEM_INT_DATA {
            frame: MavFrame::MAV_FRAME_BODY_FRD,
            ..local_item(0, 0.1, 0.1)
        };
        assert_eq!(
            interpret(&frame, &home, &world).unwrap_err().result,
            MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME
        );
        let speed = MISSION_ITEM_INT_DATA {
            command: MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            ..local_item(0, 9.0, 9.0)
        };
        assert_eq!(
            interpret(&speed, &home, &world),
            Ok(None),
            "skipped, not refused"
        );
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
        let out = upload.on_count(peer(), &count(MAX_MISSION_ITEMS + 1), 0);
        assert_eq!(acks(&out), vec![MavMissionResult::MAV_MISSION_NO_SPACE]);
        let out = upload.on_count(peer(), &count(0), 0);
        assert_eq!(committed(&out), Some(Mission::default()));
        upload.on_count(peer(), &count(2), 0);
        let mut now = 0;
        let mut requests = 0;
        loop {
            now += UPLOAD_RETRY_MS;
            let out = upload.on_tick(now);
            if !acks(&out).is_empty() {
                assert_eq!(
                    acks(&out),
                    vec![MavMissionResult::MAV_MISSION_OPERATION_CANCELLED]
                );
                break;
            }
            requests += 1;
        }
        assert_eq!(requests, UPLOAD_MAX_RETRIES);
        assert!(!upload.in_progress());
    }

    fn mission(points: &[(f64, f64)]) -> Mission {
        let (home, world) = (Home::default(), World::default());
        Mission {
            items: points
                .iter()
                .enumerate()
                .map(|(i, &(x, y))| {
                    let item = local_item(i as u16, x, y);
                    let waypoint = interpret(&item, &home, &world).unwrap();
                    StoredItem { item, waypoint }
                })
                .collect(),
        }
    }

    #[test]
    fn run_reaches_waypoints_in_order_and_holds_at_the_last() {
        let mut run = MissionRun::default();
        run.replace(mission(&[(0.0, 0.0), (0.5, 0.0)]));
        assert_eq!(run.state, RunState::NotStarted);
        assert_eq!(run.target(Target::ORIGIN), Target::ORIGIN);
        assert!(run.start(None));
        assert_eq!(
            run.update(&State::START, 0.01),
            vec![RunEvent::Reached(0), RunEvent::Current(1)]
        );
        assert!((run.target(Target::ORIGIN).x_m - 0.5).abs() < 1e-6);
        assert!(run.update(&State::START, 0.02).is_empty());
        let there = State {
            x_m: 0.5,
            ..State::START
        };
        assert_eq!(
            run.update(&there, 0.03),
            vec![RunEvent::Reached(1), RunEvent::Complete]
        );
        assert_eq!(run.state, RunState::Complete);
        assert!(
            (run.target(Target::ORIGIN).x_m - 0.5).abs() < 1e-6,
            "holds at the last"
        );
    }

    #[test]
    fn holds_wait_and_set_current_checks_range() {
        let mut m = mission(&[(0.0, 0.0), (0.3, 0.0)]);
        m.items[0].waypoint.as_mut().unwrap().hold_secs = 1.0;
        let mut run = MissionRun::default();
        run.replace(m);
        run.start(None);
        assert_eq!(run.update(&State::START, 0.0), vec![RunEvent::Reached(0)]);
        assert!(run.update(&State::START, 0.5).is_empty());
        assert_eq!(run.update(&State::START, 1.0), vec![RunEvent::Current(1)]);
        assert!(!run.set_current(7));
        assert!(run.set_current(0));
    }
}
