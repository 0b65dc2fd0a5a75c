"""What a training stage is told: the policy, the data, the stage and its schedule.

Kept apart from ``train`` (which needs torch) so the command line can be built from
``TrainConfig`` without importing a deep-learning stack.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from occbench.policies.univiewvla.errors import UniviewVLAError

VIEW_INPUTS = ("two_camera", "three_camera", "univiewvla")
"""The three policies of the model family, by the views they read."""

STAGES = ("tokenizer", "world", "action")
SIZES = ("tiny", "base")
DEFAULT_STEPS = {"tiny": {"tokenizer": 300, "world": 200, "action": 300},
                 "base": {"tokenizer": 20000, "world": 50000, "action": 50000}}  # fmt: skip

@dataclass(frozen=True)
class TrainConfig:
    """One training stage.

    Attributes:
        policy: ``univiewvla``, ``two_camera`` or ``three_camera``.
        datasets: a ring-replayed occbench dataset to train on (repeatable).
        stage: ``tokenizer``, ``world`` or ``action``.
        size: model size preset, ``tiny`` or ``base``.
        out: the checkpoint folder written.
        init: the checkpoint the stage starts from (None: ``out``; ignored by ``tokenizer``).
        steps: optimiser steps (None: the preset's default for the stage).
        batch_size: examples per step (per process).
        lr: AdamW learning rate.
        device: ``cpu`` or ``cuda``.
        side_view: the physical third camera of ``three_camera``.
        views: candidate ring views (None: every ring camera the datasets have).
        seed: seed of initialisation and example sampling.
        threads: torch CPU threads (0: torch's default).
        codes_cache: a folder keeping every frame's VQ codes per (datasets, cameras, VQ
            weights), so later stages skip decoding and encoding (None: no cache).
    """

    policy: str = field(metadata={"choices": ("univiewvla", "two_camera", "three_camera")})
    datasets: tuple[Path, ...] = field(metadata={"flag": "--dataset"})
    stage: str = field(metadata={"choices": ("tokenizer", "world", "action")})
    size: str = field(default="tiny", metadata={"flag": "--config", "choices": ("tiny", "base")})
    out: Path = field(default=Path("checkpoints/univiewvla"), metadata={"metavar": "CKPT_DIR"})
    init: Path | None = None
    steps: int | None = None
    batch_size: int = 4
    lr: float = 3e-4
    device: str = "cpu"
    side_view: str = "ring_120"
    views: tuple[str, ...] | None = field(default=None, metadata={"cli": False})
    seed: int = 0
    threads: int = 0
    codes_cache: Path | None = None

    def __post_init__(self) -> None:
        if self.policy not in VIEW_INPUTS:
            raise UniviewVLAError(f"--policy must be one of {', '.join(VIEW_INPUTS)}")
        if self.stage not in STAGES:
            raise UniviewVLAError(f"--stage must be one of {', '.join(STAGES)}")
        if self.size not in SIZES:
            raise UniviewVLAError(f"--config must be one of {', '.join(SIZES)}")
        if not self.datasets:
            raise UniviewVLAError("no --dataset given")

    @property
    def n_steps(self) -> int:
        """The steps this stage runs."""
        return self.steps if self.steps is not None else DEFAULT_STEPS[self.size][self.stage]
