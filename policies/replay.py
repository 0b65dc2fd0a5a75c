"""Replay: play back a recorded episode's actions, open-loop.

From a file (``path=``), or, with ``shift=K``, the replay-blind baseline of the
criticality certificate: in the episode from init state i it plays the actions the
scripted expert takes from init state i + K (wrapping), recorded in a private env of
the same task under the same protocol. It acts as if the layout were the one it saw.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.protocol import EpisodeContext

HOLD_OPEN = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])
DEFAULT_MAX_STEPS = 600


class ReplayPolicy:
    """Plays the actions of a recorded episode, then holds still."""

    @dataclass(frozen=True)
    class Config:
        """Options of the replay policy.

        Attributes:
            path: a ``.npy`` array (T, 7) of actions, or an ``.npz`` with an ``actions``
                array (T, 7) or a list of episodes ``actions_<i>``.
            episode: which ``actions_<i>`` of an ``.npz`` to play (default: ``actions``).
            shift: instead of a file, the scripted expert's actions from init state
                i + shift of the episode's task (the replay-blind baseline; privileged:
                it runs the expert in an env of its own).
        """

        path: Path | None = None
        episode: int | None = None
        shift: int | None = None

    needs = Needs(cameras=(), state=False)

    def __init__(self, config: Config | None = None) -> None:
        self.config = config or self.Config()
        self._t = 0
        self._hold = HOLD_OPEN
        self._recorded: dict[tuple[str, int], np.ndarray] = {}
        self._env: Any = None
        self._env_task: str | None = None
        if self.config.shift is not None:
            if self.config.path is not None:
                raise PolicyError("replay: give path= or shift=, not both")
            self.needs = Needs(cameras=(), state=False, privileged=True)
            self.actions = np.zeros((0, 7))
            return
        if self.config.path is None:
            raise PolicyError(
                "the replay policy needs --policy-arg path=ACTIONS_FILE (or shift=K)"
            )
        self.actions = load_actions(Path(self.config.path), self.config.episode)

    def reset(self, task: EpisodeContext) -> None:
        """Start from the first recorded action (with ``shift``: record them first)."""
        self._t = 0
        if self.config.shift is not None:
            from occbench import catalog

            n = catalog.task_info(task.task_id).init_states
            if n < 1:
                raise PolicyError(f"replay shift=: {task.task_id} has no init states")
            source = ((task.init_index or 0) + self.config.shift) % n
            key = (task.task_id, source)
            if key not in self._recorded:
                self._recorded[key] = self._expert_actions(task.task_id, source)
            self.actions = self._recorded[key]
            self._hold = np.zeros(7)
            self._hold[6] = self.actions[-1, 6] if len(self.actions) else HOLD_OPEN[6]

    def _expert_actions(self, task_id: str, source: int) -> np.ndarray:
        """The scripted expert's actions (as executed) from init state ``source``."""
        from occbench import catalog, protocol
        from occbench.env import OccEnv
        from occbench.policies.scripted import ScriptedPolicy

        if self._env_task != task_id:
            if self._env is not None:
                self._env.close()
            self._env, self._env_task = OccEnv(task_id, cameras=()), task_id
        env = self._env
        max_steps = catalog.max_steps(task_id) or DEFAULT_MAX_STEPS
        obs, info = protocol.start_episode(env, seed=source, init_index=source)
        expert = ScriptedPolicy()
        expert.reset(
            EpisodeContext(task_id, env.problem, env.scene_view(), seed=source, init_index=source)
        )
        actions: list[np.ndarray] = []
        while not info["success"] and len(actions) < max_steps:
            for a in np.atleast_2d(np.asarray(expert.act(obs), dtype=np.float64)):
                a = np.clip(a, -1.0, 1.0)
                obs, _, _, _, info = env.step(a)
                actions.append(a)
                if info["success"] or len(actions) >= max_steps:
                    break
        return np.array(actions).reshape(-1, 7)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The next recorded action; once they run out, the open-gripper no-op (file) or
        the last gripper command held still (``shift``)."""
        if self._t >= len(self.actions):
            return self._hold.copy()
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
