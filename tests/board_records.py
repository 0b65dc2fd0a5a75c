"""What the committed boards record, for tests that replay it."""

import json

from occbench import catalog
from occbench.eval import leaderboard


def expert_records(task: str) -> list[dict]:
    """The scripted expert's records of ``task`` on its look's committed board."""
    root = leaderboard.look_root(catalog.find_task(task)[0].name)
    rows = (root / "submissions" / "scripted-expert-privileged.episodes.jsonl").read_text()
    return [r for r in map(json.loads, rows.splitlines()) if r["task"] == task]


def first_solved(task: str) -> int:
    """The first init state the look's committed board records the expert solving."""
    return min(r["init_index"] for r in expert_records(task) if r["success"])
