"""Mission files as ground stations write them, read and written for the gcs-scripts.

- `.plan`: QGroundControl's JSON plan: `mission.items` (simple items), `plannedHomePosition`.
  Complex items (surveys, corridor scans) are refused by name: QGroundControl expands them only
  as it uploads. A geofence or rally points are reported as not used.
- `.waypoints` / `.txt`: `QGC WPL 110`, as QGroundControl, Mission Planner and MAVProxy's
  `wp save` write it: item 0 is the home, the rest are the mission.
- `.csv`: a header `x,y` (sim plane, metres: x North, y up) or `lat,lon,alt` (degrees, metres
  above home); each row a NAV_WAYPOINT.

The format is told by the extension, else by the content. Items are `Item`s in the units files
carry (degrees, metres); `encode_xy` gives MISSION_ITEM_INT's integers exactly as the Rust side
(`sitl_link::mission_file`) does, so a file uploaded here and the same file read by
`trainer eval --targets` land on the same bits. docs/sitl.md, "Mission files", says which frames
and commands are flown, skipped or refused.

Copy this file with sitl_link.py and the script you use; it needs only the standard library.
"""

import csv
import json
import math
import os
from typing import NamedTuple

MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_CMD_NAV_WAYPOINT = 16
RELATIVE_FRAMES = (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
AMSL_FRAMES = (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT)


class Item(NamedTuple):
    """One mission item in file units: x, y degrees (metres in LOCAL_NED), z metres."""
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: float
    y: float
    z: float
    autocontinue: int = 1


class Mission(NamedTuple):
    kind: str  # "plan", "wpl" or "csv"
    home: tuple | None  # (lat, lon, alt AMSL) where the file was planned
    items: list
    unused: list  # sentences: what the file has that an upload does not carry


def round_half_away(value):
    """Rounds as Rust's f64::round does (half away from zero), not as Python's round."""
    if not math.isfinite(value):
        return 0  # as Rust's `as i32` turns NaN into 0: a number validation can refuse
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


def encode_xy(frame, value):
    """An x or y in file units as MISSION_ITEM_INT carries it."""
    if frame == MAV_FRAME_LOCAL_NED:
        return round_half_away(value * 1e4)
    if frame == MAV_FRAME_MISSION:
        return round_half_away(value)  # params 5 and 6 of a command without a position
    return round_half_away(value * 1e7)


def decode_xy(frame, value):
    """The file units of MISSION_ITEM_INT's x or y."""
    if frame == MAV_FRAME_LOCAL_NED:
        return value / 1e4
    if frame == MAV_FRAME_MISSION:
        return float(value)
    return value / 1e7


def item_of_message(msg):
    """The Item of a pymavlink MISSION_ITEM_INT."""
    return Item(msg.frame, msg.command, msg.param1, msg.param2, msg.param3, msg.param4,
                decode_xy(msg.frame, msg.x), decode_xy(msg.frame, msg.y), msg.z, msg.autocontinue)


def kind_of(path, text):
    extension = os.path.splitext(path)[1].lower()
    if extension == ".plan":
        return "plan"
    if extension in (".waypoints", ".txt"):
        return "wpl"
    if extension == ".csv":
        return "csv"
    stripped = text.lstrip()
    if stripped.startswith("{"):
        return "plan"
    if stripped.startswith("QGC WPL"):
        return "wpl"
    return "csv"


def read_mission(path, radius=0.0):
    """The Mission of a file; exits with a message naming the file and line or item when it is
    not one. CSV rows get `radius` as their acceptance radius (param2; 0: the vehicle's)."""
    with open(path, newline="") as f:
        text = f.read()
    kind = kind_of(path, text)
    try:
        if kind == "plan":
            return _read_plan(text)
        if kind == "wpl":
            return _read_wpl(text)
        return _read_csv(text, radius)
    except ValueError as e:
        raise SystemExit(f"{path}: {e}") from None


def _number(value):
    return math.nan if value is None else float(value)  # QGroundControl writes NaN as null


def _read_plan(text):
    try:
        plan = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"not a QGroundControl plan: {e}") from None
    if plan.get("fileType") != "Plan" or "mission" not in plan:
        raise ValueError("not a QGroundControl plan (no fileType Plan with a mission)")
    mission = plan["mission"]
    home = mission.get("plannedHomePosition")
    home = tuple(_number(v) for v in home) if isinstance(home, list) and len(home) == 3 else None
    items = []
    for index, item in enumerate(mission.get("items", [])):
        if item.get("type") == "ComplexItem":
            raise ValueError(
                f"mission item {index}: a {item.get('complexItemType', 'unnamed')!r} complex item; "
                "QGroundControl expands those into simple items only as it uploads: upload the "
                "plan from QGroundControl, or save its mission as simple items")
        if item.get("type") != "SimpleItem":
            raise ValueError(f"mission item {index}: type {item.get('type')!r}, expected 'SimpleItem'")
        params = item.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise ValueError(f"mission item {index}: params is not a list of 7")
        try:
            frame, command = int(item["frame"]), int(item["command"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"mission item {index}: no whole-number frame and command") from None
        p = [_number(v) for v in params]
        items.append(Item(frame, command, *p, int(bool(item.get("autoContinue", True)))))
    unused = []
    fence = plan.get("geoFence", {})
    polygons, circles = len(fence.get("polygons", [])), len(fence.get("circles", []))
    if polygons + circles:
        unused.append(f"geofence: {polygons} polygons and {circles} circles not used "
                      "(the vehicle's fence is its [world] bounds)")
    rally = len(plan.get("rallyPoints", {}).get("points", []))
    if rally:
        unused.append(f"rally points: {rally} not used")
    return Mission("plan", home, items, unused)


def _read_wpl(text):
    lines = text.splitlines()
    if not lines or lines[0].strip() != "QGC WPL 110":
        raise ValueError(f"line 1: {lines[0].strip() if lines else ''!r}: not 'QGC WPL 110'")
    home, items = None, []
    for number, raw in enumerate(lines[1:], start=2):
        row = raw.strip()
        if not row or row.startswith("#"):
            continue
        fields = row.split()
        if len(fields) != 12:
            raise ValueError(f"line {number}: {len(fields)} fields, expected 12")
        try:
            frame, command, autocontinue = int(fields[2]), int(fields[3]), int(fields[11])
            values = [float(v) for v in fields[4:11]]
        except ValueError:
            raise ValueError(f"line {number}: not a waypoint line: {row!r}") from None
        if home is None:
            home = tuple(values[4:7])  # item 0: the home, not a mission item
            continue
        items.append(Item(frame, command, *values, autocontinue))
    return Mission("wpl", home, items, [])


def _read_csv(text, radius):
    rows = list(csv.DictReader(text.splitlines()))
    if not rows:
        raise ValueError("no waypoints")
    fields = set(rows[0].keys())
    if {"x", "y"} <= fields:
        columns = ("x", "y")
    elif {"lat", "lon", "alt"} <= fields:
        columns = ("lat", "lon", "alt")
    else:
        raise ValueError("header must be x,y or lat,lon,alt")
    items = []
    for line, row in enumerate(rows, start=2):
        try:
            values = [float(row[c]) for c in columns]
        except (TypeError, ValueError) as e:
            raise ValueError(f"line {line}: {e}") from None
        if columns == ("x", "y"):
            north, up = values
            items.append(Item(MAV_FRAME_LOCAL_NED, MAV_CMD_NAV_WAYPOINT, 0.0, radius, 0.0, math.nan,
                              north, 0.0, -up))
        else:
            lat, lon, alt = values
            items.append(Item(MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV_CMD_NAV_WAYPOINT, 0.0, radius,
                              0.0, math.nan, lat, lon, alt))
    return Mission("csv", None, items, [])


def relative_waypoints(items, home):
    """(lat, lon, altitude above home, acceptance radius) of each NAV_WAYPOINT, in MAVSDK's
    MissionItem terms; `home` is (lat, lon, alt AMSL), the vehicle's. Other commands are left
    out (MAVSDK's missions are waypoints only); the autopilot would skip them anyway."""
    from sitl_link import latitude_at  # the autopilot's spherical model
    points = []
    for item in items:
        if item.command != MAV_CMD_NAV_WAYPOINT:
            continue
        radius = item.param2 if math.isfinite(item.param2) else 0.0
        if item.frame == MAV_FRAME_LOCAL_NED:
            points.append((latitude_at(home[0], item.x), home[1], -item.z, radius))
        elif item.frame in AMSL_FRAMES:
            points.append((item.x, item.y, item.z - home[2], radius))
        else:
            points.append((item.x, item.y, item.z, radius))
    return points


def write_mission(path, items, home, kind=None):
    """Writes `items` (Item) to `path` as a plan, a WPL file or (csv) the waypoints' x,y in the
    sim plane, each the f64 the autopilot flies; `kind` defaults to the extension's. `home` is
    (lat, lon, alt AMSL), the vehicle's. Returns the kind written."""
    kind = kind or kind_of(path, "")
    if kind == "plan":
        text = json.dumps(_plan(items, home), indent=4) + "\n"
    elif kind == "wpl":
        text = _wpl(items, home)
    else:
        text = _xy_csv(items, home)
    with open(path, "w") as f:
        f.write(text)
    return kind


def _json_number(value):
    return None if isinstance(value, float) and math.isnan(value) else value


def _plan(items, home):
    listed = []
    for index, item in enumerate(items):
        entry = {
            "autoContinue": bool(item.autocontinue),
            "command": item.command,
            "doJumpId": index + 1,
            "frame": item.frame,
            "params": [_json_number(v) for v in (item.param1, item.param2, item.param3, item.param4,
                                                 item.x, item.y, item.z)],
            "type": "SimpleItem",
        }
        if item.frame in RELATIVE_FRAMES + AMSL_FRAMES:
            entry.update({"AMSLAltAboveTerrain": None, "Altitude": _json_number(item.z),
                          "AltitudeMode": 1 if item.frame in RELATIVE_FRAMES else 2})
        listed.append(entry)
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 15,
            "firmwareType": 12,  # PX4
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": 5,
            "items": listed,
            "plannedHomePosition": list(home),
            "vehicleType": 2,  # multirotor
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def _wpl(items, home):
    # repr: the shortest decimal that reads back as the same number.
    lines = ["QGC WPL 110", "\t".join(["0", "1", "0", "16", "0", "0", "0", "0",
                                        *(repr(float(v)) for v in home), "1"])]
    for seq, item in enumerate(items, start=1):
        lines.append("\t".join([str(seq), "0", str(item.frame), str(item.command),
                                *(repr(float(v)) for v in (item.param1, item.param2, item.param3,
                                                           item.param4, item.x, item.y, item.z)),
                                str(item.autocontinue)]))
    return "\n".join(lines) + "\n"


def _xy_csv(items, home):
    from sitl_link import north_of  # the autopilot's spherical model
    rows = ["x,y"]
    for item in items:
        if item.command != MAV_CMD_NAV_WAYPOINT:
            continue
        if item.frame == MAV_FRAME_LOCAL_NED:
            x, y = item.x, -item.z
        else:
            x = north_of(home[0], item.x)
            y = item.z - home[2] if item.frame in AMSL_FRAMES else item.z
        rows.append(f"{x!r},{y!r}")
    return "\n".join(rows) + "\n"
