"""Section 2's ring statements on scene8_moka over many expert episodes, per look.

    python tools/section2.py scene8_moka --states 50 --json out/section2_lite.json
    python tools/section2.py occlusion/scene8_moka --states 50 --json out/section2_libero.json

Runs the certificate's expert episodes (every 2nd frame, 128 px) from the first
``--states`` init states of each task given (default: scene8_moka in both looks), reads
``occbench.suite.section2`` on each, and prints a markdown table: each number's median
(min-max) and how many episodes hold each statement. About 15 s per episode in the lite
look and 30 s in LIBERO's world on one core.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from occbench.suite.certify import certify_task
from occbench.suite.section2 import (
    DIP_FRAMES,
    DROP,
    EARLY_FRAMES,
    EARLY_MIN,
    LATE_FRAMES,
    MARGIN_AT_80,
    statements,
    summary,
)

ROWS = (
    ("ring_120_at_80", "ring_120 at step 80"),
    ("ring_300_at_80", "ring_300 at step 80"),
    ("ring_240_early", f"ring_240 early (first {EARLY_FRAMES} frames)"),
    ("ring_240_late", f"ring_240 late (last {LATE_FRAMES} frames)"),
    ("ring_240_dip", f"ring_240's lowest {2 * DIP_FRAMES}-step stretch"),  # every 2nd frame
    ("ring_240_dip_step", "... starting at policy step"),
)


def main() -> None:
    """Measure the tasks given and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tasks", nargs="*", default=["scene8_moka", "occlusion/scene8_moka"])
    ap.add_argument("--states", type=int, default=50)
    ap.add_argument("--json", type=Path, help="write the per-episode numbers and summaries")
    args = ap.parse_args()
    doc = {}
    for task in args.tasks:
        cert = certify_task(task, states=args.states, every=2)
        rows = [statements(e) for e in cert.episodes]
        doc[task] = {"summary": summary(rows), "episodes": [r.as_json() for r in rows]}
    print("| | " + " | ".join(doc) + " |")
    print("|---|" + "---|" * len(doc))
    for key, label in ROWS:
        cells = []
        for d in doc.values():
            s = d["summary"][key]
            fmt = "{:.0f}" if key.endswith("step") else "{:.2f}"
            cells.append(
                f"{fmt.format(s['median'])} ({fmt.format(s['min'])}-{fmt.format(s['max'])})"
            )
        print(f"| {label} | " + " | ".join(cells) + " |")
    for key, label in (
        ("sees_better_at_80", f"120 beats 300 at step 80 by {MARGIN_AT_80}"),
        ("ring_120_above_300_at_80", "120 above 300 at step 80"),
        ("self_occluded_later", f"240 at least {EARLY_MIN:.2f} early, {DROP} lower late"),
    ):
        cells = [f"{d['summary'][key]}/{d['summary']['episodes']}" for d in doc.values()]
        print(f"| {label} | " + " | ".join(cells) + " |")
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
