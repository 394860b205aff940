#!/usr/bin/env python3
"""Fly a mission file's waypoints with MAVSDK (the `mavsdk` 4.x package, its bundled library).

Connects like any MAVSDK app (`udpin://0.0.0.0:14540`, the autopilot's API link), waits for
the autopilot, arms, uploads a mission of waypoints in the global relative-altitude frame
(MAVSDK's MissionItem), starts it (MAVSDK sends DO_SET_MODE with PX4's AUTO.MISSION) and
follows mission_progress until finished. The file is what upload_mission.py reads (a `.plan`,
a `.waypoints` file, or a CSV with header `x,y`, sim plane metres north of home and up, or
`lat,lon,alt`); its NAV_WAYPOINTs are flown (MAVSDK's missions are waypoints only), placed
around the home read from the autopilot's telemetry.

Prints, one line each:
    autopilot found (system 1)
    armed=True in_air=True position north=0.000 m up=0.000 m pitch=0.0 deg
    uploaded 4 items
    progress 1/4
    ...
    finished
and exits 0 when the mission is finished; 2 when MAVSDK reports an error; 3 on a timeout.

    python3 fly_mission_mavsdk.py waypoints.csv --connect udpin://0.0.0.0:14540
"""

import argparse
import math
import sys
import threading
import time

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.telemetry import Telemetry

from mission_files import read_mission, relative_waypoints
from sitl_link import north_of, poll_until


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("waypoints", help="mission file: .plan, .waypoints/.txt, or CSV with header x,y or lat,lon,alt")
    parser.add_argument("--connect", default="udpin://0.0.0.0:14540", help="MAVSDK connection URL")
    parser.add_argument("--radius", type=float, default=0.0,
                        help="acceptance radius of CSV rows, m (default 0: the vehicle's NAV_ACC_RAD, 0.1 m "
                             "unless set); plan and WPL items keep their own")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    return parser.parse_args()


def main() -> int:
    args = parse_args()
    args.mission = read_mission(args.waypoints, args.radius)  # a bad file is refused before connecting

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    mavsdk.add_any_connection(args.connect)
    system = mavsdk.first_autopilot(timeout_s=min(args.timeout, 30.0))
    if system is None:
        print("timed out: no autopilot discovered", flush=True)
        return 3
    print(f"autopilot found (system {system.get_system_id()})", flush=True)
    try:
        return fly(system, args, time.monotonic() + args.timeout)
    except Exception as e:  # MAVSDK raises its own errors with the result in them
        print(f"error: {e}", flush=True)
        return 2
    finally:
        mavsdk.destroy()


def fly(system, args, deadline) -> int:
    """Arms, uploads and flies the mission; the exit code."""
    action, mission, telemetry = Action(system), Mission(system), Telemetry(system)

    def wait_until(read, valid, what):
        """Telemetry arrives after discovery: poll until it holds a real value."""
        return poll_until(read, valid, what, deadline)

    try:
        home = wait_until(telemetry.home, lambda h: math.isfinite(h.latitude_deg), "home position")
        wait_until(telemetry.position, lambda p: math.isfinite(p.latitude_deg), "position")
    except TimeoutError as e:
        print(f"timed out: {e}", flush=True)
        return 3

    action.arm()  # already armed in the air: ACCEPTED, as PX4 does
    wait_until(telemetry.armed, bool, "armed state")  # from the next HEARTBEAT
    position, attitude = telemetry.position(), telemetry.attitude_euler()
    north = north_of(home.latitude_deg, position.latitude_deg)
    print(
        f"armed={telemetry.armed()} in_air={telemetry.in_air()} position north={north:.3f} m "
        f"up={position.relative_altitude_m:.3f} m pitch={attitude.pitch_deg:.1f} deg",
        flush=True,
    )
    home_position = (home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)
    items = [
        MissionItem(
            latitude_deg=lat,
            longitude_deg=lon,
            relative_altitude_m=alt,
            is_fly_through=True,
            acceptance_radius_m=radius,
        )
        for lat, lon, alt, radius in relative_waypoints(args.mission.items, home_position)
    ]
    mission.upload_mission(MissionPlan(items))
    print(f"uploaded {len(items)} items", flush=True)
    return follow(mission, deadline)


def follow(mission, deadline) -> int:
    """Starts the mission and prints its progress until it is finished (0) or time is up (3)."""
    finished = threading.Event()
    last = [None]

    def on_progress(progress, _user_data=None):
        if (progress.current, progress.total) != last[0]:
            last[0] = (progress.current, progress.total)
            print(f"progress {progress.current}/{progress.total}", flush=True)
        if progress.total > 0 and progress.current >= progress.total:
            finished.set()

    mission.subscribe_mission_progress(on_progress)
    mission.start_mission()
    while not finished.is_set() and time.monotonic() < deadline:
        if mission.is_mission_finished():
            finished.set()
            break
        finished.wait(0.2)
    if not finished.is_set():
        print("timed out before the mission finished", flush=True)
        return 3
    print("finished", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
