"""The scripted expert: privileged state, waypoints through the OSC controller, no images.

One plan per task, registered by task id with ``@plan``; ``ScriptedPolicy`` runs the
plan of the task it is reset with.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from occbench.errors import OccbenchError
from occbench.policies.base import Needs
from occbench.policies.scripted.motion import Motion
from occbench.protocol import WARMUP_ACTION, EpisodeContext
from occbench.scene.view import SceneView

PlanFn = Callable[[Motion, SceneView], Iterator[np.ndarray]]
PLANS: dict[str, PlanFn] = {}


class NoPlanError(OccbenchError, LookupError):
    """A task the scripted expert has no plan for."""


def plan_key(task_id: str) -> str:
    """The plan of a task id: its file's stem for every look of a shipped folder
    (``occlusion/scene2_bowl`` and ``scene2_bowl`` play one plan), else the id."""
    from occbench import catalog

    found = catalog.find_task(task_id) if "/" in task_id else None
    if found is not None and isinstance(found[0], catalog.FolderSuite):
        return found[0].stem(found[1])
    return task_id


def plan(task_id: str) -> Callable[[PlanFn], PlanFn]:
    """Register ``fn`` as the scripted plan of ``task_id``."""

    def register(fn: PlanFn) -> PlanFn:
        PLANS[task_id] = fn
        return fn

    return register


class ScriptedPolicy:
    """The task's scripted expert (privileged state, no images); holds still when done."""

    @dataclass(frozen=True)
    class Config:
        """No options: the plan is chosen by the task."""

    needs = Needs(cameras=(), state=True, privileged=True)

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        self._actions: Iterator[np.ndarray] = iter(())
        self._hold = WARMUP_ACTION

    def unsupported(self, task_id: str) -> str | None:
        """Why the expert cannot play ``task_id`` (no plan), or None: asked before a run."""
        from occbench.policies.scripted import plans

        task_id = plan_key(task_id)
        plans.load(task_id)
        if task_id in PLANS:
            return None
        return (
            f"the scripted expert has no plan for {task_id!r}; "
            f"it knows: {', '.join(plans.available())}"
        )

    def reset(self, task: EpisodeContext) -> None:
        """Start the task's plan on its live simulation."""
        why = self.unsupported(task.task_id)
        if why:
            raise NoPlanError(why)
        if task.view is None:
            raise ValueError("the scripted expert needs privileged access (EpisodeContext.view)")
        motion = Motion(task.view)
        self._actions = PLANS[plan_key(task.task_id)](motion, task.view)
        self._hold = WARMUP_ACTION.copy()

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The plan's next action, or the last gripper command held still when it is done."""
        try:
            action = next(self._actions)
        except StopIteration:
            return self._hold
        self._hold = np.zeros(7)
        self._hold[6] = action[6]
        return action
