"""The scripted expert: privileged state, waypoints through the OSC controller, no images.

One plan per task, registered by task id with ``@plan``; ``ScriptedPolicy`` runs the
plan of the task it is reset with. With ``cue=mean`` it is the cue-blind expert of the
criticality certificate: the same plan, reading the task's critical cue at its mean
place over the task's init states (``occbench.scene.cue.CueShift``) instead of where it is.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.policies.scripted.errors import NoPlanError
from occbench.policies.scripted.motion import Motion
from occbench.protocol import WARMUP_ACTION, EpisodeContext
from occbench.scene.view import SceneView

PlanFn = Callable[[Motion, SceneView], Iterator[np.ndarray]]
PLANS: dict[str, PlanFn] = {}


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
        """Options of the scripted expert (the plan is chosen by the task).

        Attributes:
            cue: ``sighted`` reads the critical cue where it is; ``mean`` reads it at its
                mean place over the task's init states (the cue-blind expert).
        """

        cue: str = "sighted"

    CUE_MODES = ("sighted", "mean")
    needs = Needs(cameras=(), state=True, privileged=True)

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        if self.config.cue not in self.CUE_MODES:
            raise PolicyError(
                f"scripted: cue={self.config.cue!r} is not one of {', '.join(self.CUE_MODES)}"
            )
        self._actions: Iterator[np.ndarray] = iter(())
        self._hold = WARMUP_ACTION
        self._shift: Any = None
        self._poses: dict[str, list] = {}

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
        view = task.view
        self._shift = None
        if self.config.cue == "mean":
            view, self._shift = self._cue_blind_view(task)
        motion = Motion(view)
        self._actions = PLANS[plan_key(task.task_id)](motion, view)
        self._hold = WARMUP_ACTION.copy()

    def _cue_blind_view(self, task: EpisodeContext) -> tuple[SceneView, Any]:
        """A view of the live simulation with the cue moved to its mean place."""
        from occbench import catalog, init_states
        from occbench.scene import cue

        view = task.view
        assert view is not None
        if task.task_id not in self._poses:
            path = catalog.init_state_file(task.task_id)
            if path is None:
                raise PolicyError(f"scripted cue=mean: {task.task_id} has no init states")
            states = init_states.load(path).states
            self._poses[task.task_id] = cue.cue_poses(view.model, view.index, task.problem, states)
        poses = self._poses[task.task_id]
        if task.init_index is None:
            start = cue.pose_now(view.model, view.data, view.index, task.problem)
        else:
            start = poses[task.init_index % len(poses)]
        shift = cue.CueShift(
            view.model, view.data, view.index, task.problem, start, cue.mean_pose(poses)
        )
        return SceneView(view.index, view.model, shift.data, view.eef_site), shift

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The plan's next action, or the last gripper command held still when it is done."""
        if self._shift is not None:
            self._shift.refresh()
        try:
            action = next(self._actions)
        except StopIteration:
            return self._hold
        self._hold = np.zeros(7)
        self._hold[6] = action[6]
        return action
