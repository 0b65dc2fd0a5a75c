"""The task's scripted expert as a device: demonstrations without a person (tests, CI, bulk data).

It reads the simulation through the episode's privileged view, as the expert does
in ``occbench score``, and presses no buttons: the episode ends when the task's
success has held long enough, or at the session's step limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from occbench.collectors.base import DeviceError, DeviceInput
from occbench.policies.scripted import NoPlanError, ScriptedPolicy
from occbench.protocol import EpisodeContext


class ScriptedDevice:
    """The scripted expert of the task (``occbench.policies.scripted``), unpaced by default."""

    @dataclass(frozen=True)
    class Config:
        """No options: the plan is chosen by the task."""

    paced: ClassVar[bool] = False

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        self._policy = ScriptedPolicy()
        self._pending: list[np.ndarray] = []

    def open(self) -> None:
        """Nothing to claim."""

    def usage(self) -> str:
        """What it does."""
        return "scripted expert: no controls; Ctrl-C quits (the episode in progress is dropped)"

    def reset(self, episode: EpisodeContext) -> None:
        """Start the task's plan on the live simulation."""
        try:
            self._policy.reset(
                EpisodeContext(
                    episode.task_id,
                    episode.problem,
                    episode.view,
                    seed=episode.seed,
                    init_index=episode.init_index,
                )
            )
        except NoPlanError as exc:
            raise DeviceError(f"scripted: {exc}") from None
        self._pending = []

    def read(self) -> DeviceInput:
        """The plan's next action (a chunk is played out one action per step)."""
        if not self._pending:
            out = np.asarray(self._policy.act({}), dtype=np.float64)
            self._pending = list(out) if out.ndim == 2 else [out]
        action = self._pending.pop(0)
        return DeviceInput(np.clip(action, -1.0, 1.0), frozenset(), {"expert": action.tolist()})

    def close(self) -> None:
        """Nothing to release."""
