#!/usr/bin/env python3
"""Download the autopilot's mission with pymavlink and print it as CSV.

Local items (frame 1) print as `seq,frame,x,y` in the sim plane (x North, y up, metres);
global items as `seq,frame,lat,lon,alt`. Skipped commands print their command number.
Exit 0 when printed, 3 when the autopilot does not answer.

    python3 download_mission.py --connect udpin:0.0.0.0:14550
"""

import argparse
import sys

from sitl_link import Link, degrees_from_e7, local_from_e4, mavlink

MAV = mavlink()


def main() -> int:
    """Exit 0: printed; 3: no answer (timed out)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550")
    parser.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file (as the autopilot's)")
    args = parser.parse_args()
    try:
        link = Link(args.connect, timeout=30.0, signing_key=args.signing_key)
        items = link.download()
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
