"""A task's best fixed view, as its suite records it: read, never measured, here.

``occbench certify --record`` measures it (``TaskCertificate.best_view``: the ring camera
with the highest mean cue visibility over the scripted expert's episodes) and writes it
into the task's ``suite.json`` entry as ``best_view`` (``occbench.suite.views``). The
Three-Camera baseline (``side_view=manual``) and UniviewVLA's ``views=manual`` (the
paper's Manual row) read it here, from the catalog. Reading needs neither the simulator
nor torch, and nothing of ``occbench.suite`` (which runs the expert policy).
"""

from __future__ import annotations

from typing import Any

from occbench import catalog
from occbench.errors import BestViewError


def _entry(task: str) -> tuple[dict[str, Any], str]:
    """The task's ``suite.json`` entry (of its look) and its id."""
    found = catalog.find_task(task)
    if found is None:
        return {}, task
    suite, task_id = found
    entry = getattr(suite, "entry", None)
    return (entry(task_id) if callable(entry) else {}), task_id


def best_view(task: str) -> str:
    """The ring camera ``suite.json`` records as ``task``'s best fixed view (per look)."""
    entry, task_id = _entry(task)
    best = entry.get("best_view")
    if not best:
        raise BestViewError(
            f"{task}: its suite records no best fixed view; measure it with "
            f"`occbench certify {task_id} --record`"
        )
    return str(best["camera"])


def best_views(suite: str = "occlusion-lite") -> dict[str, str]:
    """Task id -> best fixed view, for every task of a shipped suite (look) that records one."""
    found = catalog.suite(suite)
    out = {}
    for task_id in found.task_files():
        entry = found.entry(task_id) if isinstance(found, catalog.FolderSuite) else {}
        if entry.get("best_view"):
            out[task_id] = str(entry["best_view"]["camera"])
    return out


def every_best_view() -> set[str]:
    """The cameras any shipped suite (look) records as a task's best fixed view."""
    return {cam for name in catalog.shipped_suites() for cam in best_views(name).values()}
