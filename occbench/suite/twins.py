"""Unoccluded twins: a task with its occluder moved, and the check that the agent view sees.

A twin (``tasks/twins/``, made by ``tools/make_twins.py``) is the reference of the
occlusion gap (issue 30): the same learner on the same task with the cue in sight. Its
certificate is the occlusion certificate's agent-view measurement turned around: along
the scripted expert's episodes from the first ``states`` init states (the same frames,
``occbench.suite.certify.expert_trace``), the agent view's mean cue visibility over the
whole episode must be at least ``VISIBLE_MIN`` (0.70), averaged over the episodes.
``occbench certify TWIN --visible [--record]`` measures it; ``--record`` writes it into the
twin's ``suite.json`` entry as ``visible``, with the twin file's sha256 it was made on.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

from occbench.suite.certify import EVERY, SIZE, CertifyError, expert_trace

VISIBLE_MIN = 0.70
CAMERA = "agentview"
STATES = 3
"""Init states the check starts the expert from unless told (``certify --visible``)."""


@dataclass
class VisibleCheck:
    """The agent view's cue visibility along the expert's episodes of one task."""

    task_id: str
    critical: str
    sha256: str
    size: int
    every: int
    means: list[float] = field(default_factory=list)
    """Per episode: the agent view's mean visible fraction over its sampled frames."""
    successes: int = 0

    @property
    def value(self) -> float:
        """The mean of the episodes' means."""
        return sum(self.means) / len(self.means) if self.means else 0.0

    @property
    def passed(self) -> bool:
        """At least ``VISIBLE_MIN`` on average."""
        return bool(self.means) and self.value >= VISIBLE_MIN

    def as_json(self) -> dict[str, Any]:
        """What ``--record`` stores and ``--json`` prints."""
        return {
            "camera": CAMERA,
            "critical_object": self.critical,
            "agent_view_episode_mean": round(self.value, 4),
            "min": VISIBLE_MIN,
            "ok": self.passed,
            "episodes": len(self.means),
            "expert_successes": self.successes,
            "per_episode": [round(m, 4) for m in self.means],
            "every": self.every,
            "size": self.size,
            "sha256": self.sha256,
        }


def visible_check(
    task_id: str, *, states: int = STATES, size: int = SIZE, every: int = EVERY
) -> VisibleCheck:
    """Measure the agent view's cue visibility along the expert from the first ``states``."""
    from occbench import catalog
    from occbench.env import OccEnv
    from occbench.scene.render import CameraRenderer
    from occbench.scene.visibility import targets_of

    if states < 1:
        raise CertifyError(f"--states must be at least 1, got {states}")
    path = catalog.resolve(task_id)
    env = OccEnv(task_id, cameras=())
    renderer = CameraRenderer(env.model)
    try:
        n = min(states, len(env.load_init_states()))
        critical, _ = targets_of(env)
        sha = hashlib.sha256(path.read_bytes()).hexdigest()
        check = VisibleCheck(task_id, critical.name, sha, size, every)
        max_steps = catalog.max_steps(task_id) or 600
        for i in range(n):
            trace = expert_trace(
                env, renderer, task_id, i, [CAMERA], critical,
                size=size, every=every, max_steps=max_steps,
            )  # fmt: skip
            check.means.append(trace.mean(CAMERA))
            check.successes += trace.success
        return check
    finally:
        renderer.close()
        env.close()


def record(check: VisibleCheck) -> str:
    """Write ``check`` into its task's ``suite.json`` entry as ``visible``; the file."""
    from occbench import catalog

    found = catalog.find_task(check.task_id)
    if found is None or not isinstance(found[0], catalog.FolderSuite):
        raise CertifyError(f"{check.task_id}: not a task of a folder with a suite.json")
    suite, task_id = found
    meta = catalog.suite_meta(suite.name)
    meta.setdefault("tasks", {}).setdefault(suite.stem(task_id), {})["visible"] = check.as_json()
    return str(catalog.write_suite_meta(suite.name, meta))


def twin_of(task_id: str) -> str | None:
    """The task a twin doubles (``twin-lite/scene2_bowl``: ``scene2_bowl``), None if not a twin."""
    from occbench import catalog

    found = catalog.find_task(task_id)
    if found is None or not isinstance(found[0], catalog.FolderSuite):
        return None
    entry = found[0].entry(found[1])
    return entry.get("twin_of")


def format_table(checks: dict[str, VisibleCheck]) -> str:
    """One line per task: the agent view's episode mean against the bound."""
    rows = ["| task | cue | agent view, episode mean | expert | >= 0.70 |", "|---|---|---|---|---|"]
    for t, c in checks.items():
        rows.append(
            f"| {t} | {c.critical} | {c.value:.2f} ({', '.join(f'{m:.2f}' for m in c.means)}) "
            f"| {c.successes}/{len(c.means)} | {'yes' if c.passed else 'no'} |"
        )
    return "\n".join(rows)
