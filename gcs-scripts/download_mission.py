#!/usr/bin/env python3
"""Download the autopilot's mission with pymavlink and print it as CSV.

Local items (frame 1) print as `seq,frame,x,y` in the sim plane (x North, y up, metres);
global items as `seq,frame,lat,lon,alt`. Skipped commands print their command number.

    python3 download_mission.py --connect udpin:0.0.0.0:14550
"""

import argparse
import sys

from upload_mission import MAV, Link


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550")
    parser.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file (as the autopilot's)")
    args = parser.parse_args()
    link = Link(args.connect, timeout=30.0, signing_key=args.signing_key)
    items = link.download()
    print(f"count {len(items)}")
    for item in items:
        if item.command != MAV.MAV_CMD_NAV_WAYPOINT:
            print(f"{item.seq},command={item.command}")
        elif item.frame == MAV.MAV_FRAME_LOCAL_NED:
            print(f"{item.seq},{item.frame},{item.x / 1e4:.4f},{-item.z:.4f}")
        else:
            print(f"{item.seq},{item.frame},{item.x / 1e7:.7f},{item.y / 1e7:.7f},{item.z:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
