"""Whether a board's rows describe today's suite, or are history.

A row keeps, in its manifest, the sha256 of each task file it was scored on, the hash of
each task's model and of its init states. When any of them no longer matches what the
suite ships, the row's numbers were measured on other layouts: ``leaderboard build``
labels such a board "History" on its page (``note``). ``leaderboard add`` refuses such
runs for the boards it files into; an experiment board keeps its old rows, labelled.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from occbench import catalog


def changed(sub: dict[str, Any], tasks: Sequence[str]) -> dict[str, list[str]]:
    """``{task: [what changed]}`` for each of ``tasks`` whose task file, model or init
    states differ from the row's manifest (``"no longer ships"`` for a task that is gone)."""
    from occbench.eval.score import model_hash

    manifest = sub.get("manifest", {})
    out: dict[str, list[str]] = {}
    for task in tasks:
        if catalog.find_task(task) is None:
            out[task] = ["no longer ships"]
            continue
        now = (("task file", "task_sha256", lambda t: catalog.task_info(t).problem.sha256),
               ("model", "model_hash", model_hash),
               ("init states", "init_state_sha256", catalog.init_state_sha256))  # fmt: skip
        diff = [what for what, key, today in now
                if (manifest.get(key) or {}).get(task) != today(task)]  # fmt: skip
        if diff:
            out[task] = diff
    return out


def note(subs: Sequence[dict[str, Any]], tasks: Sequence[str]) -> str:
    """The board's history label: empty when every row matches today's suite, else which
    rows were scored on what that has changed since."""
    stale = []
    for sub in subs:
        diff = changed(sub, tasks)
        if diff:
            where = "; ".join(f"{t}: {', '.join(w)}" for t, w in diff.items())
            stale.append(f"{sub['name']} ({where})")
    if not stale:
        return ""
    return (
        "History: scored on task files, models or init states that are not today's, so these "
        "numbers do not describe the tasks as they ship now. Changed since: "
        + "; ".join(stale) + "."
    )
