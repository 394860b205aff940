#!/usr/bin/env python3
"""Download the autopilot's mission with pymavlink, print it as CSV, and write it to a file.

Local items (frame 1) print as `seq,frame,x,y` in the sim plane (x North, y up, metres);
global items as `seq,frame,lat,lon,alt`. Skipped commands print their command number.
Exit 0 when printed, 3 when the autopilot does not answer.

    python3 download_mission.py --connect udpin:0.0.0.0:14550 --out mission.plan

`--out FILE` writes the mission by the file's extension (mission_files.py): `.plan` (a
QGroundControl plan, the vehicle's home as its plannedHomePosition), `.waypoints` / `.txt` (WPL
110, item 0 the vehicle's home) or `.csv` (as --csv below). Every item is written as the autopilot
stores it, so a plan uploaded with upload_mission.py comes back item for item.

`--csv FILE` also writes the waypoints as a target set (`x,y`, the sim plane) with every
coordinate the f64 the autopilot flies, for `trainer eval --targets FILE`: a SITL mission
then replays exactly, whatever decimals its own CSV had (docs/sitl.md, "Replaying a SITL
flight offline"). A local item's north is its int32 / 1e4 and its up minus its f32 z, as the
autopilot reads them; a global item is placed north of the home the autopilot reports
(HOME_POSITION, degrees x 1e7: exact when the configured home latitude has at most 7
decimals, as the default's), its up the f32 relative altitude.
"""

import argparse
import sys

from mission_files import item_of_message, write_mission
from sitl_link import Link, degrees_from_e7, local_from_e4, mavlink

MAV = mavlink()


def home_position(link):
    """(lat, lon, alt AMSL) of the home the autopilot reports: asked for with
    GET_HOME_POSITION, which it answers before its COMMAND_ACK (and streams besides)."""
    ts, tc = link.target
    for _ in range(3):
        link.m.mav.command_long_send(ts, tc, MAV.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
        home = link.recv({"HOME_POSITION"}, 2.0)
        if home is not None:
            return degrees_from_e7(home.latitude), degrees_from_e7(home.longitude), home.altitude / 1000
    raise TimeoutError("no HOME_POSITION")


def flown_warnings(items):
    """A warning for each waypoint `trainer eval` flies otherwise (a hold, an acceptance
    radius of its own)."""
    warnings = []
    for item in items:
        if item.command != MAV.MAV_CMD_NAV_WAYPOINT:
            continue  # the autopilot skips it too
        if item.param1 > 0:
            warnings.append(f"item {item.seq}: a hold of {item.param1} s, which trainer eval does not fly")
        if item.param2 > 0:
            warnings.append(
                f"item {item.seq}: an acceptance radius of {item.param2} m; trainer eval hits at "
                "its [world] hit_radius_m")
    return warnings


def main() -> int:
    """Exit 0: printed; 3: no answer (timed out)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550")
    parser.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file (as the autopilot's)")
    parser.add_argument("--csv", default=None, metavar="FILE",
                        help="also write the waypoints as a target set (x,y) exactly as flown, "
                             "for trainer eval --targets")
    parser.add_argument("--out", default=None, metavar="FILE",
                        help="also write the mission to FILE: .plan, .waypoints/.txt or .csv")
    args = parser.parse_args()
    try:
        link = Link(args.connect, timeout=30.0, signing_key=args.signing_key)
        items = link.download()
        home = home_position(link) if args.csv is not None or args.out is not None else None
    except TimeoutError as e:
        print(f"timed out: {e}", flush=True)
        return 3
    print(f"count {len(items)}")
    for item in items:
        if item.command != MAV.MAV_CMD_NAV_WAYPOINT:
            print(f"{item.seq},command={item.command}")
        elif item.frame == MAV.MAV_FRAME_LOCAL_NED:
            print(f"{item.seq},{item.frame},{local_from_e4(item.x):.4f},{-item.z:.4f}")
        else:
            lat, lon = degrees_from_e7(item.x), degrees_from_e7(item.y)
            print(f"{item.seq},{item.frame},{lat:.7f},{lon:.7f},{item.z:.4f}")
    # --csv is always the x,y target set, whatever its name; --out goes by the extension.
    for path, kind in ((args.csv, "csv"), (args.out, None)):
        if path is None:
            continue
        kind = write_mission(path, [item_of_message(i) for i in items], home, kind)
        if kind == "csv":
            for warning in flown_warnings(items):
                print(f"warning: {warning}", file=sys.stderr)
        print(f"wrote {len(items)} items ({kind}) to {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
