#!/usr/bin/env python3
"""Upload a mission with pymavlink, start it, and follow it to the end.

The mission is a file (mission_files.py; the extension, else the content, tells which):
- a QGroundControl plan (`.plan`): its simple items as they are (frames, commands, params);
- a WPL 110 file (`.waypoints`, `.txt`): item 0 is the home, as every tool writes it, and is
  not uploaded; the rest as they are;
- a CSV with a header `x,y` (sim plane, metres: x North, y up) or `lat,lon,alt` (degrees,
  metres above home): each row a MAV_CMD_NAV_WAYPOINT (acceptance radius --radius, default the
  vehicle's).

Prints one line per event, for people and for scripts:
    uploaded 5 items
    started t=12.34s
    reached seq=0 t=13.01s (+0.67s)
    complete t=20.50s (+8.16s)
and exits 0 when the mission completes. Exit 2: the autopilot refused the mission (the
MISSION_ACK result and its STATUSTEXT are printed); 3: timed out; 1: anything else.

    python3 upload_mission.py waypoints.csv --connect udpin:0.0.0.0:14550
    python3 upload_mission.py demo_mission.plan --connect udpin:0.0.0.0:14550

With --sim-seconds S it stops S seconds of sim time after the start and prints
    window 120.00s: 31 reached
(the benchmark's count, for a mission made from a target set).
"""

import argparse
import sys
import time

from mission_files import read_mission
from sitl_link import Link, mavlink

MAV = mavlink()


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("waypoints", help="mission file: .plan, .waypoints/.txt, or CSV with header x,y or lat,lon,alt")
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550", help="pymavlink connection string")
    # 0 asks for the vehicle's own radius (NAV_ACC_RAD, an f64 0.1 m by default), as PX4 reads a
    # param2 of 0; an explicit 0.1 travels as an f32, 1.5e-9 m more than the hit radius.
    parser.add_argument("--radius", type=float, default=0.0,
                        help="acceptance radius of CSV rows, m (NAV_WAYPOINT param2; default 0: the vehicle's "
                             "NAV_ACC_RAD); plan and WPL items keep their own")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    parser.add_argument("--no-start", action="store_true", help="upload only (replaces the mission, keeps the mode)")
    parser.add_argument("--download", action="store_true", help="after uploading, download and print the mission")
    parser.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file (as the autopilot's)")
    parser.add_argument("--sim-seconds", type=float, default=None,
                        help="stop after this much sim time from the start and print how many items were reached")
    args = parser.parse_args()

    mission = read_mission(args.waypoints, args.radius)
    items = mission.items
    if mission.kind == "wpl" and mission.home is not None:
        print("item 0 is the file's home {:.7f},{:.7f},{:.2f}: not uploaded".format(*mission.home), flush=True)
    for sentence in mission.unused:
        print(f"not used: {sentence}", flush=True)
    deadline = time.monotonic() + args.timeout
    try:
        link = Link(args.connect, timeout=min(args.timeout, 30.0), signing_key=args.signing_key)
        refused = link.upload(items)
        if refused:
            print(f"refused: {refused}", flush=True)
            return 2
        print(f"uploaded {len(items)} items", flush=True)
        # A mission replaced while flying runs at once: keep what it reaches before our start.
        link.reached_early = []
        if args.download:
            for item in link.download():
                print(f"item seq={item.seq} frame={item.frame} x={item.x} y={item.y} z={item.z:.4f}", flush=True)
        if args.no_start:
            return 0
        result = link.command(MAV.MAV_CMD_MISSION_START, 0, 0)
        if result != MAV.MAV_RESULT_ACCEPTED:
            print(f"start refused: result {result}", flush=True)
            return 2
        start_ms = link.sim_ms
        print(f"started t={start_ms / 1000:.2f}s", flush=True)
        reached = 0
        for seq, ms in link.reached_early:
            reached += 1
            print(f"reached seq={seq} t={ms / 1000:.2f}s ({(ms - start_ms) / 1000:+.2f}s)", flush=True)
        link.reached_early = None
        while time.monotonic() < deadline:
            # Telemetry too, so a --sim-seconds window closes even when nothing is reached.
            msg = link.recv({"MISSION_ITEM_REACHED", "MISSION_CURRENT", "LOCAL_POSITION_NED"},
                            deadline - time.monotonic())
            if msg is None:
                break
            t = link.sim_ms / 1000
            elapsed = (link.sim_ms - start_ms) / 1000
            if args.sim_seconds is not None and elapsed > args.sim_seconds + 1e-6:
                print(f"window {args.sim_seconds:.2f}s: {reached} reached", flush=True)
                return 0
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached += 1
                print(f"reached seq={msg.seq} t={t:.2f}s (+{elapsed:.2f}s)", flush=True)
            elif msg.get_type() == "MISSION_CURRENT" and msg.mission_state == MAV.MISSION_STATE_COMPLETE \
                    and msg.total == len(items):
                print(f"complete t={t:.2f}s (+{elapsed:.2f}s)", flush=True)
                return 0
        print("timed out before the mission completed", flush=True)
        return 3
    except TimeoutError as e:
        print(f"timed out: {e}", flush=True)
        return 3


if __name__ == "__main__":
    sys.exit(main())
