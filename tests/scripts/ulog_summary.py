"""Summarises a ULog with pyulog (pinned in tests/requirements.txt), as JSON on stdout: per
topic its sample count, first and last timestamp (us), whether the timestamps only grow, and
the last sample's fields; the logged strings; the info fields.

    python3 ulog_summary.py flight.ulg
"""

import json
import math
import sys

from pyulog import ULog


def number(value):
    value = value.item() if hasattr(value, "item") else value
    return None if isinstance(value, float) and math.isnan(value) else value


def main():
    log = ULog(sys.argv[1])
    topics = {}
    for data in log.data_list:
        stamps = data.data["timestamp"]
        topics[data.name] = {
            "samples": len(stamps),
            "first_us": int(stamps[0]),
            "last_us": int(stamps[-1]),
            "increasing": bool((stamps[1:] > stamps[:-1]).all()),
            "last": {k: number(v[-1]) for k, v in data.data.items()},
        }
    summary = {
        "topics": topics,
        "logged": [[m.log_level_str(), int(m.timestamp), m.message] for m in log.logged_messages],
        "info": {k: str(v) for k, v in log.msg_info_dict.items()},
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
