"""The policy plug-in protocol: what a policy declares it needs, and how it is called.

A policy is reset once per episode with the task it faces, then asked for an action
(or a chunk of actions) per observation. It declares which observations it needs so
the runner renders only those cameras.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from occbench.protocol import EpisodeContext, PolicyUnavailable

__all__ = ["EpisodeContext", "Needs", "Policy", "PolicyUnavailable"]


@dataclass(frozen=True)
class Needs:
    """Observations a policy reads.

    Attributes:
        cameras: camera names to render (``agentview``, ``wrist``, ring cameras...).
        image_size: height and width of every image.
        state: the 8-D proprioceptive state.
        sim_state: the flattened MuJoCo state.
        privileged: live read access to the simulation (``EpisodeContext.view``), for experts.
    """

    cameras: tuple[str, ...] = ()
    image_size: int = 128
    state: bool = True
    sim_state: bool = False
    privileged: bool = False


@runtime_checkable
class Policy(Protocol):
    """A policy occbench can run."""

    needs: Needs

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode of ``task``."""
        ...

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """A (7,) action, or a (T, 7) chunk executed open-loop."""
        ...
