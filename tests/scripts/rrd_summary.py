#!/usr/bin/env python3
"""Print what a rerun recording holds, as JSON: rows per entity path and the timelines.

Used by the end-to-end tests to check the recordings the autopilot and the trainer write,
with the rerun-sdk of the same version as the Rust crate (pinned in gcs-scripts/requirements.txt).

    python3 rrd_summary.py flight.rrd
"""

import json
import sys
from collections import defaultdict

from rerun.experimental import RrdReader


def main() -> int:
    """Exit 0 with the summary printed; 2 without a file argument."""
    if len(sys.argv) != 2:
        print("usage: rrd_summary.py FILE.rrd", file=sys.stderr)
        return 2
    rows = defaultdict(int)
    timelines = defaultdict(set)
    for chunk in RrdReader(sys.argv[1]).stream():
        rows[chunk.entity_path] += chunk.num_rows
        timelines[chunk.entity_path].update(chunk.timeline_names)
    print(json.dumps({
        "rows": dict(rows),
        "timelines": {path: sorted(names) for path, names in timelines.items()},
    }, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
