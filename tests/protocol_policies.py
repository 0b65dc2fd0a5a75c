"""Policies that write down what the runner shows them, for tests/eval/test_protocol.py.

Loaded by import path (``protocol_policies:Recorder``) in spawned worker processes; each
episode's observations go to ``<dump>/<init_index>_<seed>.npz``, its context and act
calls to the record (``episode_extra``).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occbench.policies.base import Needs

CHUNK = np.array(
    [
        [0.3, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0],
        [0.0, -0.4, 0.0, 0.0, 0.0, 0.0, -1.0],
        [0.0, 0.0, 0.5, 0.0, 0.0, 0.2, 1.0],
    ]
)
"""Three different actions, so their order shows in the state."""


class Recorder:
    """Returns ``CHUNK`` (or its first row) and keeps every observation it is given."""

    @dataclass(frozen=True)
    class Config:
        """Options.

        Attributes:
            dump: the folder of the observations.
            chunk: return the whole chunk (1) or one action per call (0).
        """

        dump: str = ""
        chunk: int = 1

    needs = Needs(cameras=("agentview",), image_size=48, sim_state=True)

    def __init__(self, config=None):
        self.config = config or self.Config()

    def reset(self, task):
        self.ctx = task
        self.seen = []

    def act(self, obs):
        self.seen.append({k: np.array(v, copy=True) for k, v in obs.items()})
        return CHUNK if self.config.chunk else CHUNK[0]

    def episode_extra(self):
        name = f"{self.ctx.init_index}_{self.ctx.seed}.npz"
        arrays = {f"{k}_{i}": v for i, seen in enumerate(self.seen) for k, v in seen.items()}
        np.savez(Path(self.config.dump) / name, **arrays)
        return {
            "ctx_seed": self.ctx.seed,
            "ctx_init_index": self.ctx.init_index,
            "ctx_task": self.ctx.task_id,
            "acts": len(self.seen),
            "view_given": self.ctx.view is not None,
        }
