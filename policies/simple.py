"""Baseline policies: stand still, or act at random."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from occbench.options import check_range
from occbench.policies.base import Needs
from occbench.protocol import EpisodeContext

HOLD_OPEN = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


class NoopPolicy:
    """Holds still with the gripper open: the floor every policy should beat."""

    @dataclass(frozen=True)
    class Config:
        """No options."""

    needs = Needs(cameras=(), state=False)

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()

    def reset(self, task: EpisodeContext) -> None:
        """Nothing to prepare."""

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The open-gripper no-op."""
        return HOLD_OPEN.copy()


class RandomPolicy:
    """Uniform random actions, seeded per episode: a deterministic random baseline."""

    @dataclass(frozen=True)
    class Config:
        """Options of the random policy.

        Attributes:
            scale: actions are drawn from [-scale, scale], scale in [0, 1] (the gripper: +-1).
        """

        scale: float = 1.0

        def __post_init__(self) -> None:
            check_range("--policy-arg scale", self.scale, 0.0, 1.0)  # the env clips beyond 1

    needs = Needs(cameras=(), state=False)

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        self.rng = np.random.default_rng(0)

    def reset(self, task: EpisodeContext) -> None:
        """Seed the generator from the episode's seed."""
        self.rng = np.random.default_rng(task.seed)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """A random action."""
        a = self.rng.uniform(-self.config.scale, self.config.scale, size=7)
        a[6] = 1.0 if a[6] > 0 else -1.0
        return a
