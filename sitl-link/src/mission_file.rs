//! Mission files as ground stations write them, read into the MISSION_ITEM_INT items an upload
//! carries: QGroundControl plans (`.plan`, JSON), WPL 110 waypoint files (`.waypoints`, `.txt`:
//! QGroundControl, Mission Planner, MAVProxy's `wp save`) and the `lat,lon,alt` CSV.
//!
//! - Items are encoded as gcs-scripts' `upload_mission.py` sends them: global x/y degrees x 1e7
//!   (rounded), `LOCAL_NED` x/y metres x 1e4, `MAV_FRAME_MISSION` x/y as integers, z and the
//!   params as f32. So an item read here lands on the same bits as the same item uploaded.
//! - A WPL file's item 0 is the home, as every tool writes it; it becomes [`MissionFile::home`],
//!   not an item. A plan's home is its `plannedHomePosition`. Either is where the file was
//!   planned; the vehicle places global items against its own home.
//! - Complex items (surveys, corridor scans) are refused with their name: QGroundControl expands
//!   them into simple items only when it uploads. A plan's geofence and rally points are named in
//!   [`MissionFile::unused`]: the vehicle's fence is its `[world]` bounds.
//!
//! The `x,y` CSV (sim-plane targets) is a target set: `vehicle_sim::targets::parse_csv`.

#![allow(
    deprecated,
    reason = "frame 6 is deprecated, but it is what the CSV's rows have always been sent in"
)]

use std::path::Path;

use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavCmd, MavFrame, MavMissionType};
use num_traits::FromPrimitive;
use serde_json::Value;

use crate::frames::{Global, int};

/// The kinds of mission file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// QGroundControl's JSON plan.
    Plan,
    /// `QGC WPL 110`, tab- or space-separated, item 0 the home.
    Wpl,
    /// A CSV with a header: `lat,lon,alt` (degrees, metres above home) or `x,y` (a target set).
    Csv,
}

impl Format {
    /// The format of a file: by its extension (`.plan`, `.waypoints`, `.txt`, `.csv`), else by
    /// its content (`{` opens a plan, `QGC WPL` a waypoint file, anything else is a CSV).
    pub fn detect(path: &Path, text: &str) -> Self {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_lowercase);
        match extension.as_deref() {
            Some("plan") => Self::Plan,
            Some("waypoints") | Some("txt") => Self::Wpl,
            Some("csv") => Self::Csv,
            _ if text.trim_start().starts_with('{') => Self::Plan,
            _ if text.trim_start().starts_with("QGC WPL") => Self::Wpl,
            _ => Self::Csv,
        }
    }
}

/// A mission file's items, as an upload carries them.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionFile {
    pub format: Format,
    /// Where the file was planned (a plan's `plannedHomePosition`, a WPL file's item 0).
    pub home: Option<Global>,
    /// The items in order, `seq` from 0, in MISSION_ITEM_INT's encoding.
    pub items: Vec<MISSION_ITEM_INT_DATA>,
    /// What the file has that a mission upload does not carry, a sentence each.
    pub unused: Vec<String>,
}

/// Why a file is not a mission, naming the line or item.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MissionFileError {
    #[error("line {line}: {reason}")]
    Line { line: usize, reason: String },
    #[error("not a QGroundControl plan: {0}")]
    Plan(String),
    #[error("mission item {index}: {reason}")]
    Item { index: usize, reason: String },
    #[error(
        "mission item {index}: a {kind:?} complex item; QGroundControl expands those into \
         simple items only as it uploads: upload the plan from QGroundControl, or save its \
         mission as simple items"
    )]
    ComplexItem { index: usize, kind: String },
    #[error("an x,y CSV is a target set of sim-plane points, not a mission file")]
    TargetSet,
}

/// Reads `text` as a mission file of `format`.
pub fn parse(format: Format, text: &str) -> Result<MissionFile, MissionFileError> {
    match format {
        Format::Plan => parse_plan(text),
        Format::Wpl => parse_wpl(text),
        Format::Csv => parse_csv(text),
    }
}

/// One item from a file's numbers, encoded as an upload encodes it.
fn encode(
    seq: u16,
    frame: MavFrame,
    command: MavCmd,
    params: [f64; 7],
    autocontinue: bool,
) -> MISSION_ITEM_INT_DATA {
    let to_int: fn(f64) -> i32 = match frame {
        MavFrame::MAV_FRAME_LOCAL_NED => int::local_e4,
        // Commands without a position carry their params 5 and 6 as plain integers.
        MavFrame::MAV_FRAME_MISSION => |value| value.round() as i32,
        _ => int::degrees_e7,
    };
    MISSION_ITEM_INT_DATA {
        param1: params[0] as f32,
        param2: params[1] as f32,
        param3: params[2] as f32,
        param4: params[3] as f32,
        x: to_int(params[4]),
        y: to_int(params[5]),
        z: params[6] as f32,
        seq,
        command,
        target_system: 0,
        target_component: 0,
        frame,
        current: 0,
        autocontinue: u8::from(autocontinue),
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

fn frame_of(number: u64) -> Result<MavFrame, String> {
    u8::try_from(number)
        .ok()
        .and_then(MavFrame::from_u8)
        .ok_or_else(|| format!("frame {number} is not a MAV_FRAME"))
}

fn command_of(number: u64) -> Result<MavCmd, String> {
    u16::try_from(number)
        .ok()
        .and_then(MavCmd::from_u16)
        .ok_or_else(|| format!("command {number} is not a MAV_CMD of the common dialect"))
}

fn parse_wpl(text: &str) -> Result<MissionFile, MissionFileError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(index, line)| (index + 1, line));
    let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    if header != "QGC WPL 110" {
        return Err(MissionFileError::Line {
            line: 1,
            reason: format!("{header:?}: not \"QGC WPL 110\""),
        });
    }
    let mut home = None;
    let mut items = Vec::new();
    for (line, raw) in lines {
        let row = raw.trim();
        if row.is_empty() || row.starts_with('#') {
            continue;
        }
        let bad = |reason: String| MissionFileError::Line { line, reason };
        let fields: Vec<&str> = row.split_whitespace().collect();
        if fields.len() != 12 {
            return Err(bad(format!("{} fields, expected 12", fields.len())));
        }
        let number = |i: usize| -> Result<f64, MissionFileError> {
            fields[i]
                .parse::<f64>()
                .map_err(|_| bad(format!("field {}: {:?} is not a number", i + 1, fields[i])))
        };
        let whole = |i: usize| -> Result<u64, MissionFileError> {
            fields[i].parse::<u64>().map_err(|_| {
                bad(format!(
                    "field {}: {:?} is not a whole number",
                    i + 1,
                    fields[i]
                ))
            })
        };
        let params = [
            number(4)?,
            number(5)?,
            number(6)?,
            number(7)?,
            number(8)?,
            number(9)?,
            number(10)?,
        ];
        if home.is_none() {
            home = Some(Global {
                latitude_deg: params[4],
                longitude_deg: params[5],
                altitude_amsl_m: params[6],
            });
            continue;
        }
        let frame = frame_of(whole(2)?).map_err(bad)?;
        let command = command_of(whole(3)?).map_err(bad)?;
        let seq = u16::try_from(items.len()).map_err(|_| bad("more than 65535 items".into()))?;
        items.push(encode(seq, frame, command, params, whole(11)? != 0));
    }
    Ok(MissionFile {
        format: Format::Wpl,
        home,
        items,
        unused: Vec::new(),
    })
}

fn parse_plan(text: &str) -> Result<MissionFile, MissionFileError> {
    let plan_error = |reason: &str| MissionFileError::Plan(reason.to_owned());
    let plan: Value = serde_json::from_str(text).map_err(|e| plan_error(&e.to_string()))?;
    if plan.get("fileType").and_then(Value::as_str) != Some("Plan") {
        return Err(plan_error("no \"fileType\": \"Plan\""));
    }
    let mission = plan
        .get("mission")
        .ok_or_else(|| plan_error("no \"mission\" section"))?;
    let home = match mission.get("plannedHomePosition").and_then(Value::as_array) {
        Some(position) if position.len() == 3 => {
            let coordinate = |i: usize| position[i].as_f64().unwrap_or(f64::NAN);
            Some(Global {
                latitude_deg: coordinate(0),
                longitude_deg: coordinate(1),
                altitude_amsl_m: coordinate(2),
            })
        }
        _ => None,
    };
    let listed = mission
        .get("items")
        .and_then(Value::as_array)
        .ok_or_else(|| plan_error("no \"mission\".\"items\" list"))?;
    let mut items = Vec::with_capacity(listed.len());
    for (index, item) in listed.iter().enumerate() {
        let bad = |reason: String| MissionFileError::Item { index, reason };
        match item.get("type").and_then(Value::as_str) {
            Some("SimpleItem") => {}
            Some("ComplexItem") => {
                let kind = item.get("complexItemType").and_then(Value::as_str);
                return Err(MissionFileError::ComplexItem {
                    index,
                    kind: kind.unwrap_or("unnamed").to_owned(),
                });
            }
            other => return Err(bad(format!("type {other:?}, expected \"SimpleItem\""))),
        }
        let whole = |key: &str| {
            item.get(key)
                .and_then(Value::as_u64)
                .ok_or_else(|| bad(format!("no whole number \"{key}\"")))
        };
        let frame = frame_of(whole("frame")?).map_err(bad)?;
        let command = command_of(whole("command")?).map_err(bad)?;
        let values = item
            .get("params")
            .and_then(Value::as_array)
            .filter(|p| p.len() == 7)
            .ok_or_else(|| bad("\"params\" is not a list of 7".into()))?;
        // QGroundControl writes NaN as null.
        let params: [f64; 7] = std::array::from_fn(|i| values[i].as_f64().unwrap_or(f64::NAN));
        let autocontinue = item
            .get("autoContinue")
            .and_then(Value::as_bool)
            .unwrap_or(true);
        let seq = u16::try_from(index).map_err(|_| bad("more than 65535 items".into()))?;
        items.push(encode(seq, frame, command, params, autocontinue));
    }
    let count = |section: &str, list: &str| {
        plan.get(section)
            .and_then(|s| s.get(list))
            .and_then(Value::as_array)
            .map_or(0, Vec::len)
    };
    let mut unused = Vec::new();
    let (polygons, circles) = (count("geoFence", "polygons"), count("geoFence", "circles"));
    if polygons + circles > 0 {
        unused.push(format!(
            "geofence: {polygons} polygons and {circles} circles not used (the vehicle's fence \
             is its [world] bounds)"
        ));
    }
    let rally = count("rallyPoints", "points");
    if rally > 0 {
        unused.push(format!("rally points: {rally} not used"));
    }
    Ok(MissionFile {
        format: Format::Plan,
        home,
        items,
        unused,
    })
}

fn parse_csv(text: &str) -> Result<MissionFile, MissionFileError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(index, line)| (index + 1, line));
    let header = lines
        .next()
        .map(|(_, l)| l.trim().replace(' ', ""))
        .unwrap_or_default();
    if header == "x,y" {
        return Err(MissionFileError::TargetSet);
    }
    if header != "lat,lon,alt" {
        return Err(MissionFileError::Line {
            line: 1,
            reason: format!("header {header:?}: expected lat,lon,alt (or x,y, a target set)"),
        });
    }
    let mut items = Vec::new();
    for (line, raw) in lines {
        let row = raw.trim();
        if row.is_empty() {
            continue;
        }
        let bad = |reason: String| MissionFileError::Line { line, reason };
        let values = row
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<Vec<f64>, _>>()
            .map_err(|_| bad(format!("{row:?}: not three numbers")))?;
        let [lat, lon, alt] = values[..] else {
            return Err(bad(format!("{row:?}: not three numbers")));
        };
        let seq = u16::try_from(items.len()).map_err(|_| bad("more than 65535 items".into()))?;
        items.push(encode(
            seq,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            MavCmd::MAV_CMD_NAV_WAYPOINT,
            [0.0, 0.0, 0.0, f64::NAN, lat, lon, alt],
            true,
        ));
    }
    Ok(MissionFile {
        format: Format::Csv,
        home: None,
        items,
        unused: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The crate's folder, read when the test runs (cargo and nextest set it): a test binary
    /// cargo reuses from a clone elsewhere, sharing the target directory, reads this clone.
    fn manifest_dir() -> String {
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into())
    }

    fn qgc(name: &str) -> String {
        let path = format!("{}/../tests/data/qgroundcontrol/{name}", manifest_dir());
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
    }

    #[test]
    fn formats_are_told_by_extension_then_content() {
        let detect = |name: &str, text: &str| Format::detect(Path::new(name), text);
        assert_eq!(detect("m.plan", ""), Format::Plan);
        assert_eq!(detect("m.WAYPOINTS", ""), Format::Wpl);
        assert_eq!(detect("m.txt", ""), Format::Wpl);
        assert_eq!(detect("m.csv", "{"), Format::Csv);
        assert_eq!(detect("m", "  {\"fileType\""), Format::Plan);
        assert_eq!(detect("m", "QGC WPL 110\n"), Format::Wpl);
        assert_eq!(detect("m", "x,y\n"), Format::Csv);
    }

    #[test]
    fn a_qgroundcontrol_plan_reads_as_its_simple_items() {
        let file = parse(Format::Plan, &qgc("simple_square.plan")).unwrap();
        assert_eq!(file.items.len(), 5);
        assert_eq!(file.home.unwrap().altitude_amsl_m, 488.0);
        assert!(file.unused.is_empty());
        let takeoff = &file.items[0];
        assert_eq!(takeoff.command, MavCmd::MAV_CMD_NAV_TAKEOFF);
        assert_eq!(takeoff.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT);
        assert_eq!(
            (takeoff.x, takeoff.y, takeoff.z),
            (473_977_420, 85_455_940, 20.0)
        );
        assert!(takeoff.param4.is_nan(), "null is NaN");
        assert_eq!(file.items[4].seq, 4);
        assert_eq!(file.items[4].command, MavCmd::MAV_CMD_NAV_WAYPOINT);
    }

    #[test]
    fn a_plan_keeps_frames_commands_and_missing_altitudes() {
        let file = parse(Format::Plan, &qgc("PX4SITL-PX4-MultiRotor.plan")).unwrap();
        assert_eq!(file.items.len(), 11);
        let speed = &file.items[2];
        assert_eq!(speed.command, MavCmd::MAV_CMD_DO_CHANGE_SPEED);
        assert_eq!(speed.frame, MavFrame::MAV_FRAME_MISSION);
        assert_eq!(
            (speed.param1, speed.param2, speed.param3),
            (1.0, 10.0, -1.0)
        );
        let amsl = &file.items[3];
        assert_eq!(amsl.frame, MavFrame::MAV_FRAME_GLOBAL);
        assert_eq!(amsl.z, 638.056);
        // Terrain-following altitude: null in the file, NaN here, refused where it is placed.
        assert!(file.items[5].z.is_nan());
    }

    #[test]
    fn complex_items_and_bad_plans_are_refused_by_name() {
        let survey = r#"{"fileType": "Plan", "mission": {"items": [
            {"type": "SimpleItem", "command": 16, "frame": 3, "params": [0,0,0,null,47.4,8.5,1]},
            {"type": "ComplexItem", "complexItemType": "survey"}]}}"#;
        let error = parse(Format::Plan, survey).unwrap_err();
        assert_eq!(
            error,
            MissionFileError::ComplexItem {
                index: 1,
                kind: "survey".into()
            }
        );
        assert!(
            error.to_string().contains("\"survey\" complex item"),
            "{error}"
        );
        let short = r#"{"fileType": "Plan", "mission": {"items": [
            {"type": "SimpleItem", "command": 16, "frame": 3, "params": [0,0,0]}]}}"#;
        assert!(matches!(
            parse(Format::Plan, short),
            Err(MissionFileError::Item { index: 0, .. })
        ));
        assert!(matches!(
            parse(Format::Plan, "{"),
            Err(MissionFileError::Plan(_))
        ));
        let fenced = r#"{"fileType": "Plan", "mission": {"items": []},
            "geoFence": {"polygons": [{}], "circles": []}, "rallyPoints": {"points": [[1,2,3]]}}"#;
        let file = parse(Format::Plan, fenced).unwrap();
        assert_eq!(file.unused.len(), 2, "{:?}", file.unused);
    }

    #[test]
    fn a_mission_planner_file_has_its_home_first() {
        let file = parse(Format::Wpl, &qgc("MissionPlanner.waypoints")).unwrap();
        let home = file.home.unwrap();
        assert_eq!(
            (home.latitude_deg, home.longitude_deg, home.altitude_amsl_m),
            (47.660459, -122.103167, 5.21)
        );
        assert_eq!(file.items.len(), 5, "item 0 is the home");
        let first = &file.items[0];
        assert_eq!(
            (first.seq, first.frame),
            (0, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT)
        );
        assert_eq!(
            (first.x, first.y, first.z),
            (476_612_980, -1_221_032_740, 100.0)
        );
        assert_eq!(first.autocontinue, 1);
    }

    #[test]
    fn bad_waypoint_lines_name_their_line() {
        let error = parse(Format::Wpl, "QGC WPL 100\n").unwrap_err();
        assert!(
            matches!(error, MissionFileError::Line { line: 1, .. }),
            "{error}"
        );
        let text = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47\t8\t488\t1\n\n1\t0\t3\t16\t0\t0\n";
        assert!(matches!(
            parse(Format::Wpl, text),
            Err(MissionFileError::Line { line: 4, .. })
        ));
        let frame = "QGC WPL 110\n0 1 0 16 0 0 0 0 47 8 488 1\n1 0 99 16 0 0 0 0 47 8 1 1\n";
        let error = parse(Format::Wpl, frame).unwrap_err();
        assert!(error.to_string().contains("frame 99"), "{error}");
    }

    #[test]
    fn global_csv_rows_are_relative_waypoints() {
        let file = parse(Format::Csv, "lat,lon,alt\n47.3977429,8.545594,0.25\n").unwrap();
        let item = &file.items[0];
        assert_eq!(item.frame, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT);
        assert_eq!((item.x, item.y, item.z), (473_977_429, 85_455_940, 0.25));
        assert_eq!(
            parse(Format::Csv, "x,y\n0.1,0.2\n"),
            Err(MissionFileError::TargetSet)
        );
        assert!(matches!(
            parse(Format::Csv, "lat,lon,alt\n1,2\n"),
            Err(MissionFileError::Line { line: 2, .. })
        ));
    }
}
