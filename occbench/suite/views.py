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


def _meta(task: str) -> tuple[dict[str, Any], str]:
    from occbench import catalog

    found = catalog.find_task(task)
    if found is None:
        return {}, task
    suite, task_id = found
    meta = getattr(suite, "meta", None)
    return (meta() if callable(meta) else {}), task_id


def best_view(task: str) -> str:
    """The ring camera ``suite.json`` records as ``task``'s best fixed view."""
    meta, task_id = _meta(task)
    entry = meta.get("tasks", {}).get(task_id, {}).get("best_view")
    if not entry:
        raise BestViewError(
            f"{task}: its suite records no best fixed view; measure it with "
            f"`occbench certify {task_id} --record`"
        )
    return str(entry["camera"])


def best_views(suite: str = "occlusion") -> dict[str, str]:
    """Task id -> best fixed view, for every task of a shipped suite that records one."""
    from occbench import catalog

    tasks = catalog.suite_meta(suite).get("tasks", {})
    return {t: str(v["best_view"]["camera"]) for t, v in tasks.items() if v.get("best_view")}


def record(certs: dict[str, Any]) -> list[str]:
    """Write each certificate's best view into its task's ``suite.json``; the files written."""
    from occbench import catalog

    written = []
    for task, cert in certs.items():
        path = catalog.resolve(task)
        suite = catalog.suite_of(path)
        meta = catalog.suite_meta(suite)
        cam, mean = cert.best_view
        entry = meta.setdefault("tasks", {}).setdefault(path.stem, {})
        entry["best_view"] = {
            "camera": cam,
            "episode_mean": round(mean, 4),
            "episodes": len(cert.episodes),
            "every": cert.every,
            "size": cert.size,
            "rule": "ring camera with the highest mean cue visibility over the expert's episodes",
        }
        written.append(str(catalog.write_suite_meta(suite, meta)))
    return written
