#!/usr/bin/env python3
"""Upload a mission of waypoints with pymavlink, start it, and follow it to the end.

The CSV has a header: `x,y` (sim plane, metres: x North, y up) or `lat,lon,alt` (degrees,
metres above home). Each row becomes a MAV_CMD_NAV_WAYPOINT (acceptance radius --radius).

Prints one line per event, for people and for scripts:
    uploaded 5 items
    started t=12.34s
    reached seq=0 t=13.01s (+0.67s)
    complete t=20.50s (+8.16s)
and exits 0 when the mission completes. Exit 2: the autopilot refused the mission (the
MISSION_ACK result and its STATUSTEXT are printed); 3: timed out; 1: anything else.

    python3 upload_mission.py waypoints.csv --connect udpin:0.0.0.0:14550

With --sim-seconds S it stops S seconds of sim time after the start and prints
    window 120.00s: 31 reached
(the benchmark's count, for a mission made from a target set).
"""

import argparse
import csv
import hashlib
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")  # speak MAVLink 2 from the first message on
from pymavlink import mavutil  # noqa: E402

MAV = mavutil.mavlink


def read_waypoints(path):
    """Returns (frame, [(x, y, z)]) in MISSION_ITEM_INT units."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no waypoints")
    fields = set(rows[0].keys())
    items = []
    for line, row in enumerate(rows, start=2):
        try:
            if {"x", "y"} <= fields:
                frame = MAV.MAV_FRAME_LOCAL_NED
                # LOCAL_NED in MISSION_ITEM_INT: x, y in metres x 1e4; z down.
                items.append((round(float(row["x"]) * 1e4), 0, -float(row["y"])))
            elif {"lat", "lon", "alt"} <= fields:
                frame = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                items.append((round(float(row["lat"]) * 1e7), round(float(row["lon"]) * 1e7), float(row["alt"])))
            else:
                raise SystemExit(f"{path}: header must be x,y or lat,lon,alt")
        except ValueError as e:
            raise SystemExit(f"{path}: line {line}: {e}")
    return frame, items


def read_signing_key(path):
    """The autopilot's key file format: 64 hex digits, or a passphrase whose SHA-256 is the key."""
    with open(path) as f:
        text = f.read().strip()
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode()).digest()


class Link:
    def __init__(self, connect, timeout, signing_key=None):
        self.m = mavutil.mavlink_connection(connect, source_system=255, source_component=190)
        if signing_key is not None:
            self.m.setup_signing(read_signing_key(signing_key), sign_outgoing=True)
        hb = self.m.wait_heartbeat(timeout=timeout)
        if hb is None:
            raise TimeoutError(f"no heartbeat on {connect} within {timeout} s")
        self.target = (self.m.target_system, self.m.target_component or 1)
        self.sim_ms = 0
        self.statustexts = []
        self._last_chunk_id = 0
        # MISSION_ITEM_REACHED seen while waiting for something else (seq, sim ms), when on.
        self.reached_early = None

    def recv(self, types, timeout):
        """Next message of `types`, tracking sim time and STATUSTEXT on the way."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.m.recv_match(blocking=True, timeout=left)
            if msg is None:
                return None
            kind = msg.get_type()
            if hasattr(msg, "time_boot_ms"):
                self.sim_ms = max(self.sim_ms, msg.time_boot_ms)
            if kind == "STATUSTEXT":
                # MAVLink 2 splits long texts into chunks sharing a non-zero id.
                chunk_id = getattr(msg, "id", 0)
                if chunk_id and getattr(msg, "chunk_seq", 0) > 0 and self.statustexts \
                        and self._last_chunk_id == chunk_id:
                    self.statustexts[-1] += msg.text
                else:
                    self.statustexts.append(msg.text)
                self._last_chunk_id = chunk_id
            if kind in types:
                return msg
            if kind == "MISSION_ITEM_REACHED" and self.reached_early is not None:
                self.reached_early.append((msg.seq, self.sim_ms))

    def upload(self, frame, items, radius, retries=8):
        ts, tc = self.target
        self.statustexts.clear()
        self.m.mav.mission_count_send(ts, tc, len(items), MAV.MAV_MISSION_TYPE_MISSION)
        tries = 0
        while True:
            msg = self.recv({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"}, 2.0)
            if msg is None:
                tries += 1
                if tries > retries:
                    raise TimeoutError("mission upload: no answer")
                self.m.mav.mission_count_send(ts, tc, len(items), MAV.MAV_MISSION_TYPE_MISSION)
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == MAV.MAV_MISSION_ACCEPTED:
                    return None
                # Let the STATUSTEXT (all its chunks) that explains it arrive.
                self.recv(set(), 0.3)
                name = MAV.enums["MAV_MISSION_RESULT"][msg.type].name
                return f"{name}: {' | '.join(self.statustexts) or 'no reason given'}"
            seq = msg.seq
            if seq >= len(items):
                continue
            x, y, z = items[seq]
            self.m.mav.mission_item_int_send(
                ts, tc, seq, frame, MAV.MAV_CMD_NAV_WAYPOINT, 0, 1,
                0.0, radius, 0.0, float("nan"), x, y, z, MAV.MAV_MISSION_TYPE_MISSION)

    def download(self):
        ts, tc = self.target
        count = None
        for _ in range(10):  # the request or the answer may be lost: ask again
            self.m.mav.mission_request_list_send(ts, tc, MAV.MAV_MISSION_TYPE_MISSION)
            count = self.recv({"MISSION_COUNT"}, 1.5)
            if count is not None:
                break
        if count is None:
            raise TimeoutError("mission download: no MISSION_COUNT")
        items = []
        for seq in range(count.count):
            for _ in range(10):  # a lossy link may eat the request or the item
                self.m.mav.mission_request_int_send(ts, tc, seq, MAV.MAV_MISSION_TYPE_MISSION)
                item = self.recv({"MISSION_ITEM_INT"}, 1.0)
                if item is not None and item.seq == seq:
                    items.append(item)
                    break
            else:
                raise TimeoutError(f"mission download: no item {seq}")
        self.m.mav.mission_ack_send(ts, tc, MAV.MAV_MISSION_ACCEPTED, MAV.MAV_MISSION_TYPE_MISSION)
        return items

    def command(self, command, *params):
        ts, tc = self.target
        params = list(params) + [0.0] * (7 - len(params))
        for _ in range(3):
            self.m.mav.command_long_send(ts, tc, command, 0, *params)
            ack = self.recv({"COMMAND_ACK"}, 2.0)
            while ack is not None and ack.command != command:
                ack = self.recv({"COMMAND_ACK"}, 2.0)
            if ack is not None:
                return ack.result
        raise TimeoutError(f"no COMMAND_ACK for command {command}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("waypoints", help="CSV with header x,y or lat,lon,alt")
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550", help="pymavlink connection string")
    parser.add_argument("--radius", type=float, default=0.1, help="acceptance radius, m (NAV_WAYPOINT param2)")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    parser.add_argument("--no-start", action="store_true", help="upload only (replaces the mission, keeps the mode)")
    parser.add_argument("--download", action="store_true", help="after uploading, download and print the mission")
    parser.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file (as the autopilot's)")
    parser.add_argument("--sim-seconds", type=float, default=None,
                        help="stop after this much sim time from the start and print how many items were reached")
    args = parser.parse_args()

    frame, items = read_waypoints(args.waypoints)
    deadline = time.monotonic() + args.timeout
    try:
        link = Link(args.connect, timeout=min(args.timeout, 30.0), signing_key=args.signing_key)
        refused = link.upload(frame, items, args.radius)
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
