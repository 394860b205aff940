//! What an uploaded item means in the sim plane, and the INT <-> float item forms.

#![allow(
    deprecated,
    reason = "MISSION_ITEM, MISSION_REQUEST and frame 6 are deprecated but real clients send them"
)]

use mavlink::dialects::common::{
    MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA, MavCmd, MavFrame, MavMissionResult,
};
use sitl_link::frames::{Home, PlaneError, int, plane_point};
use vehicle_sim::{Target, World};

use super::{Refusal, Waypoint};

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
    let sim = plane_point(item.frame, item.x, item.y, item.z, home).map_err(|error| {
        let result = match error {
            PlaneError::UnsupportedFrame(_) => MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
            PlaneError::AltitudeNotANumber => MavMissionResult::MAV_MISSION_INVALID_PARAM7,
            PlaneError::OffPlane { .. } => MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y,
        };
        refuse(result, format!("item {}: {error}", item.seq))
    })?;
    let (north_m, up_m) = (sim.x, sim.y);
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
        acceptance_radius_m: (radius.is_finite() && radius > 0.0).then_some(radius),
        hold_secs: if hold.is_finite() && hold > 0.0 {
            hold
        } else {
            0.0
        },
    }))
}

/// A float MISSION_ITEM in the INT form (global frames: degrees x 1e7; local: metres x 1e4).
pub fn item_to_int(item: &MISSION_ITEM_DATA) -> MISSION_ITEM_INT_DATA {
    let to_int: fn(f64) -> i32 = match item.frame {
        MavFrame::MAV_FRAME_LOCAL_NED => int::local_e4,
        _ => int::degrees_e7,
    };
    MISSION_ITEM_INT_DATA {
        param1: item.param1,
        param2: item.param2,
        param3: item.param3,
        param4: item.param4,
        x: to_int(f64::from(item.x)),
        y: to_int(f64::from(item.y)),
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
    let (from_int, frame): (fn(i32) -> f64, _) = match item.frame {
        MavFrame::MAV_FRAME_LOCAL_NED => (int::local_from_e4, MavFrame::MAV_FRAME_LOCAL_NED),
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => (
            int::degrees_from_e7,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        ),
        other => (int::degrees_from_e7, other),
    };
    MISSION_ITEM_DATA {
        param1: item.param1,
        param2: item.param2,
        param3: item.param3,
        param4: item.param4,
        x: from_int(item.x) as f32,
        y: from_int(item.y) as f32,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::test_support::local_item;
    use sitl_link::frames::NedVector;

    #[test]
    fn frames_map_onto_the_plane() {
        let home = Home::default();
        let world = World::default();
        let w = interpret(&local_item(0, 0.3, 0.2), &home, &world)
            .unwrap()
            .unwrap();
        assert!((w.target.x_m - 0.3).abs() < 1e-6 && (w.target.y_m - 0.2).abs() < 1e-6);
        assert_eq!(w.acceptance_radius_m, None, "the default, read when flown");
        let global = MISSION_ITEM_INT_DATA {
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            x: int::degrees_e7(
                home.global_from_ned(NedVector::new(-0.4, 0.0, 0.0))
                    .latitude_deg,
            ),
            y: int::degrees_e7(home.longitude_deg),
            z: -0.25,
            param2: 0.2,
            ..local_item(1, 0.0, 0.0)
        };
        let w = interpret(&global, &home, &world).unwrap().unwrap();
        assert!((w.target.x_m + 0.4).abs() < 0.012, "{w:?}");
        assert_eq!(w.target.y_m, -0.25);
        assert!((w.radius_m(0.1) - 0.2).abs() < 1e-7);
    }

    #[test]
    fn the_plane_tolerance_and_the_fence_include_their_edges() {
        let home = Home::default();
        let world = World::default();
        let east = |e4: i32| MISSION_ITEM_INT_DATA {
            y: e4,
            ..local_item(0, 0.1, 0.1)
        };
        // 0.05 m east is on the plane, a tenth of a millimetre more is not.
        assert!(interpret(&east(500), &home, &world).is_ok());
        assert!(interpret(&east(-500), &home, &world).is_ok());
        assert!(interpret(&east(501), &home, &world).is_err());
        for (north, up) in [
            (world.x_max_m, 0.0),
            (world.x_min_m, 0.0),
            (0.0, world.y_max_m),
            (0.0, world.y_min_m),
        ] {
            let w = interpret(&local_item(0, north, up), &home, &world);
            assert!(w.is_ok(), "({north}, {up}) is on the fence: {w:?}");
        }
        let narrow = World {
            x_max_m: 0.2,
            ..world
        };
        assert_eq!(
            interpret(&local_item(0, 0.3, 0.0), &home, &narrow)
                .unwrap_err()
                .result,
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X,
            "the fence passed in is the one checked"
        );
    }

    #[test]
    fn radius_and_hold_are_read_when_positive_and_finite() {
        let home = Home::default();
        let world = World::default();
        let with = |hold: f32, radius: f32| {
            let item = MISSION_ITEM_INT_DATA {
                param1: hold,
                param2: radius,
                ..local_item(0, 0.1, 0.1)
            };
            let w = interpret(&item, &home, &world).unwrap().unwrap();
            (w.hold_secs, w.acceptance_radius_m)
        };
        assert_eq!(with(2.5, 0.2), (2.5, Some(f64::from(0.2f32))));
        assert_eq!(with(0.0, 0.0), (0.0, None));
        assert_eq!(with(-1.0, -0.3), (0.0, None));
        assert_eq!(with(f32::NAN, f32::NAN), (0.0, None));
        assert_eq!(with(f32::INFINITY, f32::INFINITY), (0.0, None));
    }

    #[test]
    fn float_items_convert_to_int_and_back() {
        let local = MISSION_ITEM_DATA {
            seq: 3,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_LOCAL_NED,
            x: 0.3,
            y: -0.02,
            z: -0.25,
            param1: 1.5,
            param2: 0.2,
            param4: f32::NAN,
            target_system: 1,
            target_component: 1,
            autocontinue: 1,
            ..Default::default()
        };
        let int = item_to_int(&local);
        assert_eq!((int.x, int.y, int.z), (3_000, -200, -0.25));
        assert_eq!(
            (int.seq, int.command, int.frame),
            (3, local.command, local.frame)
        );
        assert_eq!((int.param1, int.param2, int.autocontinue), (1.5, 0.2, 1));
        assert!(int.param4.is_nan());
        let back = item_to_float(&int);
        assert_eq!(
            (back.x, back.y, back.z, back.frame),
            (0.3, -0.02, -0.25, local.frame)
        );

        let global = MISSION_ITEM_DATA {
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            x: 47.397_74,
            y: 8.545_594,
            ..local
        };
        let int = item_to_int(&global);
        assert_eq!(int.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        assert_eq!(
            (int.x, int.y),
            (
                int::degrees_e7(47.397_74f32.into()),
                int::degrees_e7(8.545_594f32.into())
            )
        );
        // Within an f32's resolution at these degrees (~4e-6 deg).
        assert!((int.x - 473_977_400).abs() <= 40 && (int.y - 85_455_940).abs() <= 40);
        let back = item_to_float(&int);
        assert_eq!(back.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT);
        assert!((back.x - 47.397_74).abs() < 1e-5 && (back.y - 8.545_594).abs() < 1e-5);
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
}
