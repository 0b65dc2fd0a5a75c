"""Replay: play back a recorded episode's actions, open-loop."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.protocol import EpisodeContext

HOLD_OPEN = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


class ReplayPolicy:
    """Plays the actions of a recorded episode, then holds still."""

    @dataclass(frozen=True)
    class Config:
        """Options of the replay policy.

        Attributes:
            path: a ``.npy`` array (T, 7) of actions, or an ``.npz`` with an ``actions``
                array (T, 7) or a list of episodes ``actions_<i>``.
            episode: which ``actions_<i>`` of an ``.npz`` to play (default: ``actions``).
        """

        path: Path | None = None
        episode: int | None = None

    needs = Needs(cameras=(), state=False)

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        if self.config.path is None:
            raise PolicyError("the replay policy needs --policy-arg path=ACTIONS_FILE")
        self.actions = load_actions(Path(self.config.path), self.config.episode)
        self._t = 0

    def reset(self, task: EpisodeContext) -> None:
        """Start from the first recorded action."""
        self._t = 0

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The next recorded action, or the open-gripper no-op once they run out."""
        if self._t >= len(self.actions):
            return HOLD_OPEN.copy()
        self._t += 1
        return self.actions[self._t - 1]


def load_actions(path: Path, episode: int | None = None) -> np.ndarray:
    """A (T, 7) float array of actions from ``.npy`` or ``.npz``."""
    if not path.is_file():
        raise PolicyError(f"{path}: no such actions file")
    try:
        if path.suffix == ".npy":
            actions = np.load(path, allow_pickle=False)
        else:
            with np.load(path, allow_pickle=False) as z:
                key = "actions" if episode is None else f"actions_{episode}"
                if key not in z:
                    raise PolicyError(f"{path}: no array {key!r}; it has {sorted(z.files)}")
                actions = z[key]
    except ValueError as exc:
        raise PolicyError(f"{path}: cannot read actions ({exc})") from None
    actions = np.asarray(actions, dtype=np.float64)
    if actions.ndim != 2 or actions.shape[1] != 7:
        raise PolicyError(f"{path}: actions must have shape (T, 7), got {actions.shape}")
    return actions
