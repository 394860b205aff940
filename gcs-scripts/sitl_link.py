"""What the gcs-scripts share: frames and MAVLink's integer encodings, the signing key file,
and a pymavlink link to the autopilot with the mission and command protocols (mission files:
mission_files.py).

Frames (the autopilot's, docs/sitl.md "Missions and frames"): sim x is local North, sim y is
up (NED z = -y), East is 0; global positions are home plus the north offset on a sphere of
EARTH_RADIUS_M. MISSION_ITEM_INT carries LOCAL_NED x/y in metres x 1e4 and global lat/lon in
degrees x 1e7.

Copy this file with the script you use; it needs pymavlink only for `Link`.
"""

import hashlib
import math
import os
import time

os.environ.setdefault("MAVLINK20", "1")  # speak MAVLink 2 from the first message on

EARTH_RADIUS_M = 6_371_000.0


# --- frames and integer encodings -----------------------------------------------------------

def local_from_e4(value):
    return value / 1e4


def degrees_from_e7(value):
    return value / 1e7


def latitude_at(home_latitude_deg, north_m):
    """Latitude of a point north_m north of home (the autopilot's spherical model)."""
    return home_latitude_deg + math.degrees(north_m / EARTH_RADIUS_M)


def north_of(home_latitude_deg, latitude_deg):
    """North offset of a latitude from home, m."""
    return math.radians(latitude_deg - home_latitude_deg) * EARTH_RADIUS_M


def sim_from_ned(north_m, down_m):
    """The sim plane's (x, y) of a NED position (East dropped)."""
    return north_m, -down_m


# --- waiting -----------------------------------------------------------------------------

def poll_until(read, valid, what, deadline):
    """Polls `read()` (which may raise while nothing has arrived) until `valid(value)`, up to
    `deadline` (time.monotonic()); raises TimeoutError naming `what`."""
    while time.monotonic() < deadline:
        try:
            value = read()
            if valid(value):
                return value
        except Exception:  # not received yet
            pass
        time.sleep(0.1)
    raise TimeoutError(f"no {what} from the autopilot")


# --- signing ----------------------------------------------------------------------------------

def read_signing_key(path):
    """The autopilot's key file format: 64 hex digits, or a passphrase whose SHA-256 is the key."""
    with open(path) as f:
        text = f.read().strip()
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode()).digest()


# --- the link ---------------------------------------------------------------------------------

def mavlink():
    """pymavlink's MAVLink 2 common dialect (imported on first use, after MAVLINK20 is set)."""
    from pymavlink import mavutil
    return mavutil.mavlink


def connection(connect, source_component=190):
    """A pymavlink connection speaking as a GCS (system 255)."""
    from pymavlink import mavutil
    return mavutil.mavlink_connection(connect, source_system=255, source_component=source_component)


class Link:
    """A pymavlink connection to the autopilot: waits for its heartbeat, then uploads,
    downloads and commands, tracking sim time (time_boot_ms) and STATUSTEXTs on the way."""

    def __init__(self, connect, timeout, signing_key=None):
        self.MAV = mavlink()
        self.m = connection(connect)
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

    def upload(self, items, retries=8):
        """Uploads `items` (mission_files.Item); None when accepted, else the MISSION_ACK result
        and the STATUSTEXTs that say why."""
        from mission_files import encode_xy
        ts, tc = self.target
        self.statustexts.clear()
        self.m.mav.mission_count_send(ts, tc, len(items), self.MAV.MAV_MISSION_TYPE_MISSION)
        tries = 0
        while True:
            msg = self.recv({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"}, 2.0)
            if msg is None:
                tries += 1
                if tries > retries:
                    raise TimeoutError("mission upload: no answer")
                self.m.mav.mission_count_send(ts, tc, len(items), self.MAV.MAV_MISSION_TYPE_MISSION)
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == self.MAV.MAV_MISSION_ACCEPTED:
                    return None
                # Let the STATUSTEXT (all its chunks) that explains it arrive.
                self.recv(set(), 0.3)
                name = self.MAV.enums["MAV_MISSION_RESULT"][msg.type].name
                return f"{name}: {' | '.join(self.statustexts) or 'no reason given'}"
            seq = msg.seq
            if seq >= len(items):
                continue
            item = items[seq]
            self.m.mav.mission_item_int_send(
                ts, tc, seq, item.frame, item.command, 0, item.autocontinue,
                item.param1, item.param2, item.param3, item.param4,
                encode_xy(item.frame, item.x), encode_xy(item.frame, item.y), item.z,
                self.MAV.MAV_MISSION_TYPE_MISSION)

    def download(self):
        ts, tc = self.target
        count = None
        for _ in range(10):  # the request or the answer may be lost: ask again
            self.m.mav.mission_request_list_send(ts, tc, self.MAV.MAV_MISSION_TYPE_MISSION)
            count = self.recv({"MISSION_COUNT"}, 1.5)
            if count is not None:
                break
        if count is None:
            raise TimeoutError("mission download: no MISSION_COUNT")
        items = []
        for seq in range(count.count):
            for _ in range(10):  # a lossy link may eat the request or the item
                self.m.mav.mission_request_int_send(ts, tc, seq, self.MAV.MAV_MISSION_TYPE_MISSION)
                item = self.recv({"MISSION_ITEM_INT"}, 1.0)
                if item is not None and item.seq == seq:
                    items.append(item)
                    break
            else:
                raise TimeoutError(f"mission download: no item {seq}")
        self.m.mav.mission_ack_send(ts, tc, self.MAV.MAV_MISSION_ACCEPTED, self.MAV.MAV_MISSION_TYPE_MISSION)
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
