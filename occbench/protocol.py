"""What the evaluation protocol fixes, written once: rate, warm-up, start of an episode.

LIBERO's protocol, which occbench keeps: 20 Hz control; every episode starts from a
fixed init state and runs 10 warm-up steps of an open-gripper no-op before anyone
(policy, teleoperator, expert) acts; episode i of a task starts from init state
``i % n_init_states`` with seed ``seed + i``. Scoring, collection, calibration and the
certificate all start episodes through ``start_episode`` and read sub-goals through
``subgoals``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from occbench.bddl import Problem
    from occbench.scene.view import SceneView

CONTROL_HZ = 20
"""Policy steps per simulated second (robosuite's ``control_freq``)."""

GRIPPER_OPEN, GRIPPER_CLOSED = -1.0, 1.0
"""The gripper command's two ends (action dimension 6)."""

WARMUP_STEPS = 10
"""No-op steps after the init state is restored, before the first observation counts."""

WARMUP_ACTION = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, GRIPPER_OPEN])
"""The warm-up no-op: no arm motion, gripper open. Also a device's idle action."""

SEED = 0
"""The seed of episode 0 of a run on the official board (episode i is seeded ``SEED + i``)."""

STEP_TIMEOUT_S = 60.0
"""Seconds a policy step (or reset) may take before its episode is lost (``--step-timeout``)."""

INIT_STATE_RULE = "episode i starts from init state i (wrapping)"
"""How a run's episodes map to a task's init states, as the manifest records it."""

INFO_KEYS = ("success", "model_hash")
"""Keys of ``info`` that are not sub-goals."""


def init_index(episode: int, n_init_states: int) -> int:
    """The init state episode ``episode`` of a task starts from."""
    return episode % max(1, n_init_states)


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of episode ``episode`` in a run seeded ``seed``."""
    return seed + episode


def start_episode(
    env: Any,
    *,
    seed: int | None = None,
    init_index: int | None = None,
    on_frame: Callable[[int], None] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Reset ``env`` (an ``OccEnv``; to init state ``init_index`` when given), then warm up.

    Returns the observation and ``info`` after the last warm-up step: what the first
    decision is made on. ``on_frame(k)``, when given, is called after the reset (``k`` 0)
    and after each warm-up step ``k`` (1 to ``WARMUP_STEPS``), for whoever measures the
    warm-up frame by frame (the certificate).
    """
    options = {"init_state": init_index} if init_index is not None else None
    obs, info = env.reset(seed=seed, options=options)
    if on_frame is not None:
        on_frame(0)
    for k in range(1, WARMUP_STEPS + 1):
        obs, _, _, _, info = env.step(WARMUP_ACTION)
        if on_frame is not None:
            on_frame(k)
    return obs, info


def subgoals(info: dict[str, Any]) -> dict[str, bool]:
    """The goal's atoms and whether each holds, from an env's ``info``."""
    return {k: bool(v) for k, v in info.items() if k not in INFO_KEYS}


class PolicyUnavailable(Exception):
    """Raised by a policy's ``reset()`` when it cannot play at all now (its server is gone).

    The run stops with this reason before the episode starts; the episodes not played
    stay missing, so ``score --resume`` finishes the run once the policy is back. (A
    failure during an episode, a connection lost mid-episode, is that episode's error.)
    """


@dataclass(frozen=True)
class EpisodeContext:
    """What whoever acts in an episode (a policy, a device) is told when it starts.

    Attributes:
        task_id: the task's id.
        problem: the parsed task file.
        view: live read access to the simulation; only for privileged actors
            (experts, teleoperation devices), None for vision policies.
        seed: the reset seed.
        init_index: the index of the fixed init state, when one was used.
        options: free-form settings of the caller.
    """

    task_id: str
    problem: Problem
    view: SceneView | None = None
    seed: int | None = None
    init_index: int | None = None
    options: dict[str, Any] = field(default_factory=dict)
