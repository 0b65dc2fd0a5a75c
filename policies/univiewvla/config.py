"""What a training stage is told: the policy, the data, the stage and its schedule.

Kept apart from ``train`` (which needs torch) so the command line can be built from
``TrainConfig`` without importing a deep-learning stack.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from occbench.policies.univiewvla.errors import UniviewVLAError

VIEW_INPUTS = ("two_camera", "three_camera", "univiewvla")
"""The three policies of the model family, by the views they read."""

STAGES = ("tokenizer", "world", "action")
SIZES = ("tiny", "base")
DEFAULT_STEPS = {"tiny": {"tokenizer": 300, "world": 200, "action": 300},
                 "base": {"tokenizer": 20000, "world": 30000, "action": 24000}}  # fmt: skip
"""Optimiser steps per stage; ``base`` is the paper's (Appendix A: Stage 1 30K, Stage 2 24K
on LIBERO and CALVIN; the VQ tokenizer, pretrained in the paper, is trained here)."""
DEFAULT_SCHEDULE = {"tiny": {"batch_size": 4, "lr": 3e-4, "lr_min": 3e-5},
                    "base": {"batch_size": 8, "lr": 8e-5, "lr_min": 5e-6}}  # fmt: skip
"""Global batch and the cosine learning rate's ends per size; ``base`` is the paper's
(global batch 8, cosine from 8e-5 to 5e-6)."""
TOKENIZER_LR = (1e-3, 1e-5)
"""The VQ-VAE's cosine learning rate (start, end), every size."""
DEFAULT_INTERVAL = 10
"""Control steps from a frame to the world model's "next" frame (``t -> t+k``): the FAST
chunk's horizon, so the predicted frame is the one the policy sees when it plans again.
Measured by ``bench/mitc_interval.py`` (5 scripted episodes of scene8_moka and
scene4_drawer, the five ring views, a tiny VQ, rendered frames): the share of MITC's 16
kept tokens that are zero-score filler is 59.8% at k=1, 41.2% at 2, 19.1% at 5, 8.8% at
10 and 2.1% at 20."""


def cosine_lr(step: int, steps: int, lr: float, lr_min: float) -> float:
    """The learning rate of optimiser step ``step`` (0-based) of ``steps``: a cosine from
    ``lr`` at the first step to ``lr_min`` at the last, no warm-up."""
    if steps <= 1:
        return lr
    s = min(max(step, 0), steps - 1)
    return lr_min + (lr - lr_min) * 0.5 * (1.0 + math.cos(math.pi * s / (steps - 1)))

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
        batch_size: examples per optimiser step over all processes, split evenly across
            torchrun's ranks (None: the preset's, 8 for ``base`` as the paper, 4 for ``tiny``).
        lr: AdamW learning rate at the first step (None: the preset's, 8e-5 for ``base``).
        lr_min: the cosine schedule's learning rate at the last step (None: the preset's,
            5e-6 for ``base``).
        interval: control steps from a frame to the world model's next frame, ``t -> t+k``
            (None: the checkpoint's, or 10, the FAST horizon, for a new model).
        frames: where training frames come from: ``render`` (re-rendered from the stored
            simulator states, bit for bit what the policy sees at score time) or ``video``
            (decoded from the dataset's h264 mp4s, faster; 3.4% of a frame's VQ codes
            differ from the render's, more than one step of motion changes).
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
    batch_size: int | None = None
    lr: float | None = None
    lr_min: float | None = None
    interval: int | None = None
    frames: str = field(default="render", metadata={"choices": ("video", "render")})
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
        for root in self.datasets:
            if not (Path(root) / "meta" / "info.json").is_file():
                raise UniviewVLAError(f"--dataset {root}: not a dataset (no meta/info.json)")
        if self.frames not in ("video", "render"):
            raise UniviewVLAError("--frames must be video or render")
        for flag, value in (("--steps", self.steps), ("--batch-size", self.batch_size),
                            ("--interval", self.interval)):  # fmt: skip
            if value is not None and value < 1:
                raise UniviewVLAError(f"{flag} must be at least 1, got {value}")
        for flag, value in (("--lr", self.lr), ("--lr-min", self.lr_min)):
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise UniviewVLAError(f"{flag} must be a finite rate >= 0, got {value}")
        if self.learning_rates[1] > self.learning_rates[0]:
            raise UniviewVLAError(
                f"--lr-min {self.learning_rates[1]:g} is above --lr {self.learning_rates[0]:g}"
            )

    @property
    def n_steps(self) -> int:
        """The steps this stage runs."""
        return self.steps if self.steps is not None else DEFAULT_STEPS[self.size][self.stage]

    @property
    def global_batch(self) -> int:
        """Examples per optimiser step over all processes."""
        default = DEFAULT_SCHEDULE[self.size]["batch_size"]
        return self.batch_size if self.batch_size is not None else int(default)

    def rank_batch(self, world: int) -> int:
        """Examples per step of one of ``world`` processes (the global batch split evenly)."""
        if self.global_batch % world:
            raise UniviewVLAError(
                f"the global batch {self.global_batch} does not split over {world} processes; "
                f"pass --batch-size a multiple of {world}"
            )
        return self.global_batch // world

    @property
    def learning_rates(self) -> tuple[float, float]:
        """The cosine schedule's (first, last) learning rate."""
        preset = DEFAULT_SCHEDULE[self.size]
        lr = self.lr if self.lr is not None else preset["lr"]
        lr_min = self.lr_min if self.lr_min is not None else min(preset["lr_min"], lr)
        return float(lr), float(lr_min)
