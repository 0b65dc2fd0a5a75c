"""LIBERO's episode protocol, and one episode of a policy under it.

An episode starts from an init state, runs LIBERO's 10 warm-up steps of an
open-gripper no-op, then asks the policy until the goal holds or ``max_steps``
policy steps have passed. The loop itself is ``occbench.episode.run_episode``, the
one the runner uses; ``rollout`` is its shorthand for calibration and tests.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from occbench.env import OccEnv
    from occbench.episode import EpisodeRecord

WARMUP_STEPS = 10
WARMUP_ACTION = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


def rollout(
    env: OccEnv,
    policy: Any,
    task_id: str,
    *,
    max_steps: int,
    init_state: int,
    seed: int | None = None,
) -> EpisodeRecord:
    """One episode from init state ``init_state`` (no step timeout); errors end up in the record."""
    from occbench.episode import EpisodeSpec, run_episode

    spec = EpisodeSpec(
        task_id, init_state, init_state, init_state if seed is None else seed, max_steps
    )
    return run_episode(env, policy, spec, step_timeout=0)
