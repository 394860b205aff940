#!/usr/bin/env python3
"""Print position, attitude and mission progress once a second. Exit 0 after --seconds, 3 when
no heartbeat comes within 30 s.

    python3 watch.py --connect udpin:0.0.0.0:14550
"""

import argparse
import math
import sys
import time

from sitl_link import connection

STATES = {0: "unknown", 1: "no mission", 2: "not started", 3: "active", 4: "paused", 5: "complete"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550")
    parser.add_argument("--seconds", type=float, default=float("inf"), help="stop after this long")
    args = parser.parse_args()
    m = connection(args.connect, source_component=191)
    if m.wait_heartbeat(timeout=30.0) is None:
        print(f"timed out: no heartbeat on {args.connect}", flush=True)
        return 3
    latest = {}
    reached = []
    start = time.monotonic()
    next_print = start
    while time.monotonic() - start < args.seconds:
        msg = m.recv_match(blocking=True, timeout=0.2)
        if msg is not None:
            latest[msg.get_type()] = msg
            if msg.get_type() == "MISSION_ITEM_REACHED":
                reached.append(msg.seq)
        if time.monotonic() >= next_print:
            next_print += 1.0
            pos, att, cur = latest.get("LOCAL_POSITION_NED"), latest.get("ATTITUDE"), latest.get("MISSION_CURRENT")
            parts = []
            if pos:
                parts.append(f"t={pos.time_boot_ms / 1000:8.2f}s north={pos.x:+.3f} m up={-pos.z:+.3f} m")
            if att:
                parts.append(f"pitch={math.degrees(att.pitch):+6.1f} deg")
            if cur:
                parts.append(f"mission {cur.seq}/{cur.total} {STATES.get(cur.mission_state, '?')}")
            parts.append(f"reached {len(reached)}")
            print("  ".join(parts), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
