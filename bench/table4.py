"""bench/table4.sh's last step: ``table4.md``, this run's rows beside the paper's Table 4.

The paper numbers its occlusion tasks 1-6 (its Table 5 names them); its Table 4 reports
each row in that order. The columns here are the tasks run, in the paper's order, and the
paper's cells are looked up by task name, so a task list in another order (or a subset)
still puts every paper number under its own task.

    python bench/table4.py OUT TASK [TASK ...]   # reads OUT/board/submissions/*.json
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

PAPER_TASKS = ("scene1_bowl", "scene2_bowl", "scene4_wine", "scene4_drawer", "scene7_mug",
               "scene8_moka")  # fmt: skip
"""The paper's Tasks 1-6 (its Table 5: Scene1 Bowl, Scene2 Bowl, Scene4 Wine, Scene4 Drawer,
Scene7 Mug, Scene8 Moka)."""

PAPER_TABLE4 = {
    "Two-Camera Policy": (24, 68, 34, 26, 84, 4),
    "Three-Camera Policy": (52, 74, 68, 88, 100, 16),
    "UniviewVLA (Manual)": (48, 78, 66, 86, 96, 28),
    "UniviewVLA (Entropy)": (58, 88, 72, 88, 98, 36),
}
"""The paper's Table 4 rows, success rate (%) on its Tasks 1-6 in ``PAPER_TASKS`` order."""

PAPER_AVERAGE = {"Two-Camera Policy": 40.0, "Three-Camera Policy": 66.3,
                 "UniviewVLA (Manual)": 67.0, "UniviewVLA (Entropy)": 73.3}  # fmt: skip


def stem(task: str) -> str:
    """A task id's file stem (``occlusion/scene4_wine`` -> ``scene4_wine``)."""
    return task.rsplit("/", 1)[-1]


def paper_cell(row: str, task: str) -> int | None:
    """The paper's success rate (%) of ``row`` on ``task``, or None for a task it lacks."""
    name = stem(task)
    return PAPER_TABLE4[row][PAPER_TASKS.index(name)] if name in PAPER_TASKS else None


def column_order(tasks: Sequence[str]) -> list[str]:
    """The tasks run, the paper's first in its order, any others after them as given."""
    known = sorted((t for t in tasks if stem(t) in PAPER_TASKS),
                   key=lambda t: PAPER_TASKS.index(stem(t)))  # fmt: skip
    return known + [t for t in tasks if stem(t) not in PAPER_TASKS]


def markdown(rows: Mapping[str, Mapping[str, Any]], tasks: Sequence[str]) -> str:
    """``table4.md``: each of the paper's rows (``rows``: board rows by name), the paper's
    numbers in italics below it; the paper's average only when all six tasks ran."""
    cols = column_order(tasks)
    whole = sorted(stem(t) for t in cols) == sorted(PAPER_TASKS)
    lines = ["# Table 4 (occlusion tasks), this run against the paper", "",
             "Success rate (%) per task; below each row, in italics, the paper's number for "
             "the same task (its Tasks 1-6 are " + ", ".join(PAPER_TASKS) + ").", "",
             "| Method | " + " | ".join(cols) + " | Avg. |",
             "|---|" + "---:|" * (len(cols) + 1)]  # fmt: skip
    for name in PAPER_TABLE4:
        sub = rows[name]
        cells = [f"{100 * sub['tasks'][t]['success_rate']:.1f}" for t in cols]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {100 * sub['average']:.1f} |")
        paper = [paper_cell(name, t) for t in cols]
        avg = f"*{PAPER_AVERAGE[name]:.1f}*" if whole else "-"
        lines.append("| *paper* | " + " | ".join("-" if v is None else f"*{v}*" for v in paper)
                     + f" | {avg} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def board_rows(board: Path) -> dict[str, dict[str, Any]]:
    """The board's rows (``leaderboard add``'s files) by name."""
    subs = (json.loads(p.read_text()) for p in sorted((board / "submissions").glob("*.json")))
    return {s["name"]: s for s in subs}


def missing(rows: Mapping[str, Mapping[str, Any]], tasks: Sequence[str], board: Path) -> str:
    """Why ``rows`` cannot fill the table (a paper row, or a task of one, not on the board),
    or an empty string."""
    for name in PAPER_TABLE4:
        if name not in rows:
            have = ", ".join(sorted(rows)) or "none"
            return f"{board} has no row {name!r} (rows: {have}); run bench/table4.sh to the end"
        cells = rows[name].get("tasks", {})
        for task in tasks:
            if task not in cells:
                return f"{board}'s row {name!r} has no {task}"
    return ""


def main(argv: Sequence[str]) -> int:
    """Write ``OUT/table4.md`` from ``OUT/board``'s rows and print it."""
    if len(argv) < 2:
        print("usage: table4.py OUT TASK [TASK ...]", file=sys.stderr)
        return 2
    out = Path(argv[0])
    rows = board_rows(out / "board")
    why = missing(rows, argv[1:], out / "board")
    if why:
        print(f"table4.py: {why}", file=sys.stderr)
        return 2
    text = markdown(rows, argv[1:])
    (out / "table4.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
