"""Recording a task's best fixed view: the ring camera that sees its critical cue best.

``occbench certify --record`` measures it (``TaskCertificate.best_view``: the highest
mean cue visibility over the scripted expert's episodes) and writes it here into the
task's ``suite.json`` entry as ``best_view``. Policies read it through
``occbench.best_view`` (the catalog's side), which imports nothing of the suite.
"""

from __future__ import annotations

from typing import Any

from occbench.best_view import BestViewError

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
