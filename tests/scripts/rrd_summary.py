#!/usr/bin/env python3
"""Print what a rerun recording holds, as JSON: rows per entity path, the timelines, and the
views of the layout (blueprint) it carries.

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
    reader = RrdReader(sys.argv[1])
    rows = defaultdict(int)
    timelines = defaultdict(set)
    for chunk in reader.stream():
        rows[chunk.entity_path] += chunk.num_rows
        timelines[chunk.entity_path].update(chunk.timeline_names)
    print(json.dumps({
        "rows": dict(rows),
        "timelines": {path: sorted(names) for path, names in timelines.items()},
        "views": views(reader),
    }, sort_keys=True))
    return 0


def views(reader):
    """The blueprint's views as {"class": ..., "name": ..., "origin": ...}, sorted by name."""
    found = []
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            if "ViewBlueprint:class_identifier" not in batch.schema.names:
                continue
            found.append({
                "class": first(batch, "ViewBlueprint:class_identifier"),
                "name": first(batch, "ViewBlueprint:display_name"),
                "origin": first(batch, "ViewBlueprint:space_origin"),
            })
    return sorted(found, key=lambda view: view["name"])


def first(batch, column):
    """A component column's value in the batch's one row."""
    return batch.column(column).to_pylist()[0][0]


if __name__ == "__main__":
    sys.exit(main())
