"""One episode of one policy in one env, under LIBERO's protocol.

The episode starts from a reset (seeded, or from an init state), runs LIBERO's 10
warm-up steps of an open-gripper no-op, then asks the policy until the goal holds
or ``max_steps`` policy steps have passed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from occbench.env import OccEnv
from occbench.policies.base import Policy, TaskContext

WARMUP_STEPS = 10
WARMUP_ACTION = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


@dataclass
class EpisodeResult:
    """What one episode did."""

    success: bool
    steps: int
    subgoals: dict[str, bool]
    wall_s: float
    clipped: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def rollout(
    env: OccEnv,
    policy: Policy,
    task_id: str,
    *,
    max_steps: int,
    seed: int | None = None,
    init_state: int | np.ndarray | None = None,
) -> EpisodeResult:
    """Run one episode; actions outside [-1, 1] are clipped and counted."""
    t0 = time.perf_counter()
    options = {"init_state": init_state} if init_state is not None else None
    obs, info = env.reset(seed=seed, options=options)
    for _ in range(WARMUP_STEPS):
        obs, _, _, _, info = env.step(WARMUP_ACTION)
    view = env.scene_view() if policy.needs.privileged else None
    index = init_state if isinstance(init_state, (int, np.integer)) else None
    policy.reset(TaskContext(task_id, env.problem, view, seed=seed, init_index=index))
    steps = clipped = 0
    success = bool(info["success"])
    pending: list[np.ndarray] = []
    while not success and steps < max_steps:
        if not pending:
            out = np.asarray(policy.act(obs), dtype=np.float64)
            pending = list(out) if out.ndim == 2 else [out]
        action = pending.pop(0)
        if np.any(np.abs(action) > 1.0):
            clipped += 1
            action = np.clip(action, -1.0, 1.0)
        obs, _, terminated, _, info = env.step(action)
        steps += 1
        success = bool(terminated)
    subgoals = {k: v for k, v in info.items() if k not in ("success", "model_hash")}
    return EpisodeResult(success, steps, subgoals, time.perf_counter() - t0, clipped)
