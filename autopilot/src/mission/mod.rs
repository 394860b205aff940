//! Missions: what an uploaded item means in the sim plane ([`item`]), the upload state machine
//! ([`upload`]), and the run of a mission ([`run`]: current item, hits, holds). Pure: messages in, messages out, time passed
//! in; the service owns sockets and clocks.
//!
//! Decisions (docs/sitl.md, "Missions and frames"):
//! - `NAV_WAYPOINT` items are flown; every other command is stored, downloaded as uploaded, and
//!   skipped when reached (no MISSION_ITEM_REACHED for it).
//! - The position frames PX4 takes are accepted (`sitl_link::frames::plane_point`): 0 and 5
//!   (global, altitude above mean sea level), 3 and 6 (relative to home), 1 (`LOCAL_NED`, INT
//!   x/y = metres x 1e4); commands without a position may use any frame; a point more than `PLANE_TOLERANCE_M` east of the plane, or outside the geofence,
//!   is refused with a specific MISSION_ACK and a reason.
//! - An upload is committed only when its last item arrives valid; until then (and after any
//!   failure) the stored mission is the old one.

pub mod item;
pub mod run;
pub mod upload;

use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavMissionResult};
use vehicle_sim::Target;

pub use item::{interpret, item_to_float, item_to_int};
pub use run::{MissionRun, RunEvent, RunState};
pub use upload::{Peer, Upload, UploadOutput, ack, typed_ack};

/// Largest mission accepted, items. Larger uploads are refused with `MAV_MISSION_NO_SPACE`.
pub const MAX_MISSION_ITEMS: u16 = 1000;
/// Acceptance radius when NAV_WAYPOINT's param2 is 0 or NaN, m (the seed's target size): the
/// default of `[mission] default_acceptance_radius_m` (parameter NAV_ACC_RAD).
pub const DEFAULT_ACCEPTANCE_RADIUS_M: f64 = 0.1;
pub use sitl_link::frames::PLANE_TOLERANCE_M;
/// Silence after which an upload re-requests its item, ms.
pub const UPLOAD_RETRY_MS: u64 = 1_000;
/// Re-requests before an upload is given up (the old mission stays).
pub const UPLOAD_MAX_RETRIES: u32 = 8;

/// A flyable mission item in the sim plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    pub target: Target,
    /// The item's own radius (param2), m; `None`: the default, read when the waypoint is flown.
    pub acceptance_radius_m: Option<f64>,
    pub hold_secs: f64,
}

impl Waypoint {
    /// The radius the waypoint is reached within, m, given the default radius now.
    pub fn radius_m(&self, default_m: f64) -> f64 {
        self.acceptance_radius_m.unwrap_or(default_m)
    }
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

#[cfg(test)]
pub(crate) mod test_support {
    use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavCmd, MavFrame};

    /// A NAV_WAYPOINT in LOCAL_NED at (north, up).
    pub fn local_item(seq: u16, north_m: f64, up_m: f64) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            seq,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_LOCAL_NED,
            x: sitl_link::frames::int::local_e4(north_m),
            y: 0,
            z: -up_m as f32,
            ..Default::default()
        }
    }
}
