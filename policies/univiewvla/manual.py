"""The paper's manually selected best fixed view, per task, for the UniviewVLA family.

A task's best fixed view is the ring camera its ``suite.json`` records
(``occbench.best_view.best_view``: the highest mean visibility of the critical cue
over the scripted expert's episodes, measured by ``occbench certify --record``).

* ``ManualSideView`` (Three-Camera): a checkpoint is scored with the side view it was
  trained with, or refused. Empty keeps the checkpoint's; ``side_view=ring_NNN`` (or
  ``overhead``) must be the camera it was trained with; ``side_view=manual`` needs a
  checkpoint trained with ``--side-view manual``, which keeps its per-task map
  (``UniviewVLAConfig.side_views``): each task is fed its look's best view from
  ``suite.json``, and a task whose recorded best view is no longer the camera it was
  trained with is refused before the run starts (``unsupported``). A task outside the
  map (not trained on) gets its look's recorded best view. Best views are per look
  (``occlusion/<stem>`` and ``<stem>`` each have their own).
* ``ManualView`` (UniviewVLA): ``views=manual`` fixes, per task, the generated view to
  the task's best view (the paper's Manual row).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.protocol import EpisodeContext


def task_view(task_id: str) -> str:
    """The task's best fixed view, or PolicyError naming the command that records it."""
    from occbench.best_view import BestViewError, best_view

    try:
        return best_view(task_id)
    except BestViewError as exc:
        raise PolicyError(str(exc)) from None


def _is_ring(name: str) -> bool:
    return name == "overhead" or (name.startswith("ring_") and name[5:].isdigit())


class ManualSideView:
    """Three-Camera's side camera: the checkpoint's, a chosen one, or each task's best."""

    config: Any
    model: Any
    needs: Needs
    previous: dict[str, np.ndarray] | None

    def __init__(self, config: Any = None) -> None:
        super().__init__(config)  # type: ignore[call-arg]
        trained = self.model.config.side_view
        self.trained_views = dict(self.model.config.side_views)
        choice = self.config.side_view or trained
        if choice != trained and (choice == "manual" or _is_ring(choice)):
            raise PolicyError(
                f"side_view={choice}: {self.config.checkpoint} was trained with side view "
                f"{trained}; score it with that (side_view= empty) or train three_camera "
                f"with --side-view {choice}"
            )
        self.manual = choice == "manual"
        if self.manual:
            from occbench.best_view import every_best_view

            rendered = sorted(set(self.trained_views.values()) | every_best_view())
            if not rendered:
                raise PolicyError(
                    "side_view=manual: no task records a best fixed view; run "
                    "`occbench certify --suite occlusion-lite --record` (or --suite occlusion)"
                )
        elif _is_ring(choice):
            rendered = [choice]
        else:
            raise PolicyError(f"side_view={choice!r}: not manual, ring_<degrees> or overhead")
        self.side = "" if self.manual else choice
        keep = [c for c in self.needs.cameras if c != trained]
        self.needs = replace(self.needs, cameras=(*keep, *rendered))

    def unsupported(self, task_id: str) -> str | None:
        """Why ``task_id`` cannot be scored: under ``side_view=manual``, a task whose
        look's best view is not the camera the checkpoint was trained with for it."""
        if not self.manual:
            return None
        view, trained = task_view(task_id), self.trained_views.get(task_id)
        if trained is not None and trained != view:
            return (
                f"{task_id}: {self.config.checkpoint} was trained with side view {trained}, "
                f"its suite.json now records {view} as the best view; train three_camera "
                "again with --side-view manual"
            )
        return None

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode; ``side_view=manual`` takes the task's best fixed view (its
        look's recorded one, the camera the checkpoint was trained with for the task)."""
        super().reset(task)  # type: ignore[misc]
        if self.manual:
            why = self.unsupported(task.task_id)
            if why:
                raise PolicyError(why)
            self.side = task_view(task.task_id)
            if self.side not in self.needs.cameras:
                raise PolicyError(
                    f"{task.task_id}: its best view {self.side} is not among the rendered "
                    f"cameras {', '.join(self.needs.cameras)}"
                )

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The family's step, the chosen camera's image under the trained side view's name."""
        trained = self.model.config.side_view
        return super().act({**observation, trained: observation[self.side]})  # type: ignore[misc]


class ManualView:
    """UniviewVLA's ``views=manual``: the generated view fixed to each task's best view."""

    config: Any
    selector: Any

    def __init__(self, config: Any = None) -> None:
        self.manual = config is not None and config.views == "manual"
        # built as auto; reset() fixes the view once the task is known
        super().__init__(replace(config, views="auto") if self.manual else config)  # type: ignore[call-arg]

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode; ``views=manual`` fixes the task's best view."""
        if self.manual:
            from occbench.policies.univiewvla.selection import ViewSelector

            view = task_view(task.task_id)
            views = self.selector.config.views
            if view not in views:
                raise PolicyError(
                    f"{task.task_id}: its best view {view} is not one of the checkpoint's "
                    f"views {', '.join(views)}"
                )
            self.selector = ViewSelector(
                replace(self.selector.config, mode="fixed", fixed_view=view)
            )
        super().reset(task)  # type: ignore[misc]
