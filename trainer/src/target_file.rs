//! Target sets from files: the `x,y` CSV of sim-plane points, or a mission file (a
//! QGroundControl plan, a WPL 110 waypoint file, a `lat,lon,alt` CSV) whose waypoints are placed
//! on the plane as the autopilot places an uploaded mission: `sitl_link::mission_file` reads the
//! items an upload carries and `sitl_link::frames::plane_point` maps them, so a plan flown in
//! SITL and benchmarked here chases the same bits.

use std::path::Path;

use mavlink::dialects::common::MavCmd;
use sitl_link::frames::{Home, PlaneError, plane_point};
use sitl_link::mission_file::{self, Format, MissionFileError};
use vehicle_sim::targets::{self, TargetSetError};
use vehicle_sim::{Target, World};

/// Why a file is not a target set.
#[derive(Debug, thiserror::Error)]
pub enum TargetFileError {
    #[error(transparent)]
    TargetSet(#[from] TargetSetError),
    #[error(transparent)]
    Mission(#[from] MissionFileError),
    #[error("mission item {seq}: {reason}")]
    Waypoint { seq: u16, reason: String },
    #[error("no NAV_WAYPOINT items: nothing to fly to")]
    NoWaypoints,
}

/// The targets of a file's text; `path` tells its format by extension (else its content
/// does). Global items are placed against `home`, the autopilot's; items without a position
/// (DO_* commands, takeoff, return) are skipped, as the autopilot skips them in flight.
pub fn parse(
    path: &Path,
    text: &str,
    world: &World,
    home: &Home,
) -> Result<Vec<Target>, TargetFileError> {
    let format = Format::detect(path, text);
    if format == Format::Csv && is_target_set(text) {
        return Ok(targets::parse_csv(text)?);
    }
    let file = mission_file::parse(format, text)?;
    let mut set = Vec::new();
    for item in file
        .items
        .iter()
        .filter(|i| i.command == MavCmd::MAV_CMD_NAV_WAYPOINT)
    {
        let refuse = |reason: String| TargetFileError::Waypoint {
            seq: item.seq,
            reason,
        };
        let point = plane_point(item.frame, item.x, item.y, item.z, home)
            .map_err(|e: PlaneError| refuse(e.to_string()))?;
        if !world.contains(point.x, point.y) {
            return Err(refuse(format!(
                "({:.2}, {:.2}) m outside the geofence [{}, {}] x [{}, {}]",
                point.x, point.y, world.x_min_m, world.x_max_m, world.y_min_m, world.y_max_m
            )));
        }
        set.push(Target::new(point.x, point.y));
    }
    if set.is_empty() {
        return Err(TargetFileError::NoWaypoints);
    }
    Ok(set)
}

fn is_target_set(text: &str) -> bool {
    let header = text.lines().next().unwrap_or("").trim().replace(' ', "");
    !header.starts_with("lat,")
}

#[cfg(test)]
mod tests {
    use super::*;
    use sitl_link::frames::{NedVector, int};

    fn set(name: &str, text: &str) -> Result<Vec<Target>, TargetFileError> {
        parse(Path::new(name), text, &World::default(), &Home::default())
    }

    #[test]
    fn a_target_set_csv_reads_as_before() {
        let text = "x,y\n0.1,0.2\n-0.3,0.25\n";
        assert_eq!(
            set("t.csv", text).unwrap(),
            targets::parse_csv(text).unwrap()
        );
        assert!(matches!(
            set("t.csv", "x,y\n0.1\n"),
            Err(TargetFileError::TargetSet(_))
        ));
    }

    #[test]
    fn a_plan_places_its_waypoints_as_the_autopilot_does() {
        let home = Home::default();
        let north = home
            .global_from_ned(NedVector::new(0.4, 0.0, 0.0))
            .latitude_deg;
        let plan = format!(
            r#"{{"fileType": "Plan", "mission": {{"items": [
            {{"type": "SimpleItem", "command": 22, "frame": 3, "params": [0,0,0,null,{lat},{lon},0.2]}},
            {{"type": "SimpleItem", "command": 178, "frame": 2, "params": [1,0.5,-1,0,0,0,0]}},
            {{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0,0,0,null,{north},{lon},0.25]}},
            {{"type": "SimpleItem", "command": 16, "frame": 0, "params": [0,0,0,null,{lat},{lon},487.75]}}
            ]}}}}"#,
            lat = home.latitude_deg,
            lon = home.longitude_deg,
        );
        let targets = set("m.plan", &plan).unwrap();
        let latitude_e7 = int::degrees_e7(north);
        let placed = plane_point(
            mavlink::dialects::common::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            latitude_e7,
            int::degrees_e7(home.longitude_deg),
            0.25,
            &home,
        )
        .unwrap();
        assert_eq!(
            targets,
            vec![Target::new(placed.x, 0.25), Target::new(0.0, -0.25)]
        );
        assert!((targets[0].x_m - 0.4).abs() < 0.012);
    }

    #[test]
    fn a_real_plan_off_the_fence_is_refused_with_its_item() {
        let path = crate::test_support::repo_file("tests/data/qgroundcontrol/simple_square.plan");
        let text = std::fs::read_to_string(&path).unwrap();
        let error = set(&path.to_string_lossy(), &text).unwrap_err();
        // Item 0 is the takeoff (skipped); item 1 is 111 m north, 20 m up and 75 m east.
        assert!(
            error.to_string().starts_with("mission item 1: ") && error.to_string().contains("east"),
            "{error}"
        );
        assert!(matches!(
            set(
                "m.plan",
                r#"{"fileType": "Plan", "mission": {"items": []}}"#
            ),
            Err(TargetFileError::NoWaypoints)
        ));
    }
}
