"""A task's best fixed view: the ring camera that sees its critical cue best over the expert.

``occbench certify --record`` measures it (``TaskCertificate.best_view``: the highest
mean cue visibility over the scripted expert's episodes) and writes it into the
task's ``suite.json`` entry as ``best_view``. The Three-Camera baseline
(``side_view=manual``) and UniviewVLA's ``views=manual`` (the paper's Manual row) read
it here. Reading needs neither the simulator nor torch.
"""

from __future__ import annotations

from typing import Any

from occbench.errors import OccbenchError


class BestViewError(OccbenchError, LookupError):
    """A task whose suite records no best fixed view."""


def _entry(task: str) -> tuple[dict[str, Any], str]:
    """The task's ``suite.json`` entry (of its look) and its id."""
    from occbench import catalog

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
    from occbench import catalog

    found = catalog.suite(suite)
    out = {}
    for task_id in found.task_files():
        entry = found.entry(task_id) if isinstance(found, catalog.FolderSuite) else {}
        if entry.get("best_view"):
            out[task_id] = str(entry["best_view"]["camera"])
    return out


def every_best_view() -> set[str]:
    """The cameras any shipped suite (look) records as a task's best fixed view."""
    from occbench import catalog

    return {cam for name in catalog.shipped_suites() for cam in best_views(name).values()}


RULE = "ring camera with the highest mean cue visibility over the expert's episodes"


def _write_best(task: str, best: dict[str, Any]) -> str:
    """Write one task's ``best_view`` entry into its look's section of ``suite.json``."""
    from occbench import catalog

    catalog.resolve(task)
    found = catalog.find_task(task)
    assert found is not None
    suite, task_id = found
    if not isinstance(suite, catalog.FolderSuite):
        raise BestViewError(f"{task}: suite {suite.name} has no suite.json to record into")
    meta = catalog.suite_meta(suite.name)
    meta.setdefault("tasks", {}).setdefault(suite.stem(task_id), {})["best_view"] = best
    return str(catalog.write_suite_meta(suite.name, meta))


def record(certs: dict[str, Any]) -> list[str]:
    """Write each certificate's best view into its task's look in ``suite.json``; the files."""
    written = []
    for task, cert in certs.items():
        cam, mean = cert.best_view
        best = {"camera": cam, "episode_mean": round(mean, 4), "episodes": len(cert.episodes),
                "every": cert.every, "size": cert.size, "rule": RULE}  # fmt: skip
        written.append(_write_best(task, best))
    return written


def record_json(doc: dict[str, Any]) -> list[str]:
    """``record`` from a ``certify --json`` document (its ``tasks``); the files written."""
    written = []
    for task, cert in doc.get("tasks", {}).items():
        expert = cert["expert"]
        best = {"camera": cert["best_view"]["camera"],
                "episode_mean": round(cert["best_view"]["episode_mean"], 4),
                "episodes": expert["episodes"], "every": expert["every"], "size": cert["size"],
                "rule": RULE}  # fmt: skip
        written.append(_write_best(task, best))
    return written
