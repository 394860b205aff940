#!/usr/bin/env python3
"""List, read or set the autopilot's parameters with pymavlink (the MAVLink parameter protocol).

    python3 params.py --connect udpin:0.0.0.0:14550                 # every parameter
    python3 params.py --connect udpin:0.0.0.0:14550 NAV_ACC_RAD     # one
    python3 params.py --connect udpin:0.0.0.0:14550 NAV_ACC_RAD 0.3 # set, then print it

Prints `NAME = value` per parameter (integers as integers: the autopilot sends them bytewise,
as PX4) and, listing, `count N` first. Exit 0: done; 2: a set was refused (the STATUSTEXT that
says why is printed); 3: no answer.
"""

import argparse
import struct
import sys
import time

from sitl_link import Link

INT_TYPES = {1, 2, 3, 4, 5, 6}  # MAV_PARAM_TYPE_UINT8 .. INT32


def value_of(msg):
    """A PARAM_VALUE's value: an integer's bytes decoded, or the float."""
    if msg.param_type in INT_TYPES:
        return struct.unpack("<i", struct.pack("<f", msg.param_value))[0]
    return msg.param_value


def wire_of(value, param_type):
    """The float field that carries `value` for `param_type`."""
    if param_type in INT_TYPES:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def name_of(msg):
    return msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()


def show(msg):
    value = value_of(msg)
    print(f"{name_of(msg)} = {value:.6g}" if isinstance(value, float) else f"{name_of(msg)} = {value}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name", nargs="?", help="a parameter (none: list every one)")
    parser.add_argument("value", nargs="?", type=float, help="set it to this")
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550", help="pymavlink connection string")
    parser.add_argument("--timeout", type=float, default=30.0, help="give up after this many seconds")
    parser.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file (as the autopilot's)")
    args = parser.parse_args()
    try:
        link = Link(args.connect, timeout=args.timeout, signing_key=args.signing_key)
    except TimeoutError as e:
        print(f"timed out: {e}", flush=True)
        return 3
    ts, tc = link.target
    mav = link.m.mav
    deadline = time.monotonic() + args.timeout

    def wait(pick):
        while time.monotonic() < deadline:
            msg = link.recv({"PARAM_VALUE"}, deadline - time.monotonic())
            if msg is not None and pick(msg):
                return msg
        return None

    if args.name is None:
        mav.param_request_list_send(ts, tc)
        seen = {}
        count = None
        while count is None or len(seen) < count:
            msg = wait(lambda m: True)
            if msg is None:
                print(f"timed out: {len(seen)} of {count} parameters", flush=True)
                return 3
            count = msg.param_count
            seen[msg.param_index] = msg
        print(f"count {count}", flush=True)
        for index in sorted(seen):
            show(seen[index])
        return 0

    mav.param_request_read_send(ts, tc, args.name.encode(), -1)
    current = wait(lambda m: name_of(m) == args.name)
    if current is None:
        print(f"timed out: no parameter {args.name}", flush=True)
        return 3
    if args.value is None:
        show(current)
        return 0
    link.statustexts.clear()
    mav.param_set_send(ts, tc, args.name.encode(), wire_of(args.value, current.param_type), current.param_type)
    answer = wait(lambda m: name_of(m) == args.name)
    if answer is None:
        print(f"timed out: no answer to setting {args.name}", flush=True)
        return 3
    show(answer)
    link.recv(set(), 0.3)  # the STATUSTEXT of a refusal, if any
    if value_of(answer) != value_of(current) or not link.statustexts:
        return 0
    print(f"refused: {' | '.join(link.statustexts)}", flush=True)
    return 2


if __name__ == "__main__":
    sys.exit(main())
