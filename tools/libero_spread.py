"""How far LIBERO's own objects of interest move over their init states (criticality, point 5).

    python tools/libero_spread.py --json leaderboard/certificate/libero_spread.json
    python tools/libero_spread.py --from leaderboard/certificate/libero_spread.json   # table only

For each task of LIBERO's four suites: each ``:obj_of_interest`` (an object, or a site
key standing for the body holding it; regions of the table are left out), its spread over
the task's 50 init states as ``occbench.suite.criticality.object_spreads`` measures it
(the largest distance between two of its positions, in cm, and its yaw range). The table
gives, per suite, the median and largest spread of the objects, and how many move 20 cm
or more.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10")
WIDE_CM = 20.0


def measure(suites: tuple[str, ...]) -> dict:
    """Suite -> task -> object -> {cm, deg}."""
    from occbench import catalog
    from occbench.progress import tqdm
    from occbench.suite.criticality import object_spreads

    out: dict = {}
    for suite in suites:
        tasks = list(catalog.task_files(suite))
        for task in tqdm(tasks, desc=suite, unit="task"):
            spreads = object_spreads(task)
            out.setdefault(suite, {})[task] = {
                name: {"cm": s.cm, "deg": s.deg, "states": s.states}
                for name, s in spreads.items()
            }
    return out


def table(doc: dict) -> str:
    """Markdown: per suite, the objects' median and largest spread."""
    lines = [
        f"| suite | objects | median spread (cm) | largest (cm) | moving >= {WIDE_CM:.0f} cm "
        "| median yaw range (deg) |",
        "|---|---|---|---|---|---|",
    ]
    for suite, tasks in doc.items():
        cm = [o["cm"] for objs in tasks.values() for o in objs.values()]
        deg = [o["deg"] for objs in tasks.values() for o in objs.values()]
        wide = sum(c >= WIDE_CM for c in cm)
        lines.append(
            f"| {suite} | {len(cm)} | {np.median(cm):.1f} | {max(cm):.1f} | {wide} "
            f"| {np.median(deg):.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """Measure (or read) the spreads and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="write the measurements here")
    parser.add_argument("--from", dest="source", default=None, help="read them from here")
    parser.add_argument("--suites", default=",".join(SUITES))
    args = parser.parse_args(argv)
    if args.source:
        doc = json.loads(Path(args.source).read_text())
    else:
        doc = measure(tuple(args.suites.split(",")))
        if args.json:
            Path(args.json).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(table(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
