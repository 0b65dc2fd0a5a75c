"""The occlusion-gap table of the runs ``bench/gap.py`` scored (issue 30).

    python tools/gap_table.py out/gap --out leaderboard/gap

reads ``ROOT/<look>/<stem>/{two,three,twin}/score/`` (finished runs: ``summary.json``
beside ``episodes.jsonl``) and writes ``OUT/gap.md`` and ``OUT/gap.json``: per task and
look the success of each arm with 95% Wilson intervals, the occlusion gap (Twin - Two)
and the third view's recovery (Three - Two), each with the exact McNemar p value over the
paired episodes (``occbench.eval.gap``). Exit 2 on runs that cannot be paired.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from occbench.atomic import write_atomic
from occbench.eval.gap import GapError, find_runs, gap_table, to_markdown


def main(argv: list[str] | None = None) -> int:
    """Write gap.md and gap.json from the runs under ROOT."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", type=Path, help="bench/gap.py's output folder")
    p.add_argument("--out", type=Path, default=None, help="folder for gap.md/gap.json")
    args = p.parse_args(argv)
    runs = find_runs(args.root) if args.root.is_dir() else {}
    if not runs:
        print(f"gap_table: {args.root}: no finished runs (<look>/<stem>/<arm>/score)",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        doc = gap_table(runs)
    except GapError as exc:
        print(f"gap_table: {exc}", file=sys.stderr)
        return 2
    md = to_markdown(doc)
    if args.out is None:
        print(md, end="")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out / "gap.json", json.dumps(doc, indent=1) + "\n")
    write_atomic(args.out / "gap.md", md)
    print(f"wrote {args.out / 'gap.md'} and {args.out / 'gap.json'} ({len(doc['rows'])} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
