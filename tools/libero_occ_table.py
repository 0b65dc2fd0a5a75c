"""How hidden each LIBERO-Occ file's objects of interest are, beside its LIBERO original.

    nice -n 19 python tools/libero_occ_table.py /path/to/Libero-Occ --states 3 \
        [--only REGEX] > leaderboard/certificate/libero_occ.md

For each LIBERO-Occ ``.bddl`` (read where the checkout is) and the LIBERO file of the
same name in the suite it extends (``libero_goal_occluded`` -> ``libero_goal``), the
visible fraction of each ``:obj_of_interest`` from the agent view and the wrist, mean
(min) over the first ``--states`` init states of each file's own ``.pruned_init``
(``occbench.suite.certify.certify_objects``). A file that cannot be built is one line.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path

from occbench.build import TaskBuildError
from occbench.libero.dialect import layout_files
from occbench.suite.certify import ObjectReport, certify_objects

CAMERAS = ("agentview", "wrist")


def original_id(path: Path) -> str | None:
    """The LIBERO task a LIBERO-Occ file derives from (same file name), or None."""
    from occbench.libero import data
    from occbench.libero.suite import base_suite

    base = base_suite(path.parent.name)
    if base is None or not data.available():
        return None
    stems = {p.stem for p in data.bddl_files(base)}
    return f"{base}/{path.stem}" if path.stem in stems else None


def _cell(report: ObjectReport | None, camera: str, obj: str) -> str:
    if report is None or obj not in report.fractions.get(camera, {}):
        return "-"
    s = report.stat(camera, obj)
    return f"{s['mean']:.2f} ({s['min']:.2f})"


def rows(path: Path, states: int, size: int) -> list[str]:
    """The table rows of one LIBERO-Occ file (one per object of interest)."""
    occ = certify_objects(str(path), size=size, states=states)
    orig_id = original_id(path)
    orig = certify_objects(orig_id, size=size, states=states) if orig_id else None
    name = f"{path.parent.name}/{path.stem}"
    out = []
    for obj in next(iter(occ.fractions.values())):
        cells = [_cell(r, c, obj) for c in CAMERAS for r in (occ, orig)]
        out.append(f"| {name} | {obj} | " + " | ".join(cells) + " |")
    out += [f"| {name} | {obj} | a table region: not measured | | | |" for obj in occ.unmeasured]
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the markdown page; exit 2 if a file could not be built."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", nargs="?", default=os.environ.get("OCCBENCH_LIBERO_OCC"))
    p.add_argument("--states", type=int, default=3, help="init states measured per file")
    p.add_argument("--size", type=int, default=128, help="image size of the measurement")
    p.add_argument("--only", default="", help="regular expression the files' paths match")
    args = p.parse_args(argv)
    if not args.root:
        p.error("name the checkout (argument or OCCBENCH_LIBERO_OCC)")
    every = layout_files(args.root)
    files = [f for f in every if re.search(args.only, str(f))]
    if not files:
        print(f"error: {args.root}: no bddl_files/<suite>/*.bddl match", file=sys.stderr)
        return 2
    print("# LIBERO-Occ: how hidden the objects of interest are\n")
    print(
        f"Visible fraction of each `:obj_of_interest`, mean (min) over the first {args.states} "
        f"init states of each file's own `.pruned_init`, at {args.size} px; beside it the LIBERO "
        "file of the same name (`-`: LIBERO has none). Made by `tools/libero_occ_table.py`.\n"
    )
    print("| LIBERO-Occ file | object of interest | agent view, Occ | agent view, LIBERO "
          "| wrist, Occ | wrist, LIBERO |")  # fmt: skip
    print("|---|---|---:|---:|---:|---:|")
    failed = []
    for f in files:
        try:
            for line in rows(f, args.states, args.size):
                print(line, flush=True)
        except TaskBuildError as exc:
            failed.append(str(exc))
            print(exc, file=sys.stderr)
    print(f"\nMeasured {len(files) - len(failed)} of the checkout's {len(every)} files: "
          + ", ".join(f"`{f.parent.name}/{f.stem}`" for f in files) + ".")  # fmt: skip
    return 2 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
