"""The three reference policies as ``occbench score`` plug-ins: UniviewVLA and two baselines.

Each loads a checkpoint written by ``occbench train`` and acts from the two-frame
history (``t-1``, ``t``) of its input cameras and the task's instruction, executing
``execute`` steps of every decoded FAST chunk (gripper binarised) before planning again.

* ``univiewvla``: agent view + wrist. Every ``reselect_every`` steps it generates, for
  every candidate ring view, the view's 16 compact tokens and the action tokens,
  and keeps the view whose action tokens have the lowest mean entropy (``views=auto``);
  ``views=<camera>`` fixes the view (the paper's Manual row); ``views=full`` selects
  among full 625-token views (the latency comparison). Its episode records carry
  ``views`` (each re-selection: step, view, per-view entropies) and
  ``aux_tokens_per_view``.
* ``two_camera``: agent view + wrist, no generated view.
* ``three_camera``: agent view + wrist + a physical ring camera (its ``side_view``;
  ``side_view=manual``: each task's best fixed view, ``policies/univiewvla/manual.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.policies.univiewvla.errors import UniviewVLAError
from occbench.policies.univiewvla.manual import ManualSideView, ManualView
from occbench.policies.univiewvla.selection import SelectionConfig, ViewSelector
from occbench.policies.univiewvla.sequence import Context
from occbench.protocol import EpisodeContext


@dataclass(frozen=True)
class PolicyConfig:
    """Options of the UniviewVLA family's policies.

    Attributes:
        checkpoint: the folder ``occbench train`` wrote.
        views: ``auto`` (entropy selection), a ring camera (fixed view) or ``full``
            (selection among full 625-token views), ``manual`` (each task's best fixed
            view from its ``suite.json``: the paper's Manual row); UniviewVLA only.
        side_view: Three-Camera's physical third camera: empty (the checkpoint's),
            ``manual`` (each task's best fixed view) or a ring camera.
        reselect_every: policy steps between view selections (30 in the paper).
        execute: steps of each action chunk executed before planning again.
        device: ``cpu`` or ``cuda``.
        threads: torch CPU threads (0: torch's default).
    """

    checkpoint: str = ""
    views: str = "auto"
    side_view: str = ""
    reselect_every: int = 30
    execute: int = 10
    device: str = "cpu"
    threads: int = 1


class _FamilyPolicy:
    """What the three policies share: loading, encoding the frames, the action queue."""

    Config = PolicyConfig
    KIND: ClassVar[str] = ""
    needs = Needs(cameras=("agentview", "wrist"), image_size=128, state=False)

    def __init__(self, config: PolicyConfig | None = None) -> None:
        from occbench.policies.univiewvla.checkpoint import load_checkpoint

        self.config = config or PolicyConfig()
        if not self.config.checkpoint:
            raise PolicyError(
                f"{self.KIND} needs --policy-arg checkpoint=DIR (occbench train's --out)"
            )
        if self.config.threads:
            torch.set_num_threads(self.config.threads)
        try:
            ckpt = load_checkpoint(self.config.checkpoint, self.config.device)
        except UniviewVLAError as exc:
            raise PolicyError(str(exc)) from None
        self.model, self.vq = ckpt.model, ckpt.vq
        kind = self.model.config.view_inputs
        if kind != self.KIND:
            raise PolicyError(
                f"{self.config.checkpoint} holds a {kind} model; score it with --policy {kind}"
            )
        if self.vq is None:
            raise PolicyError(f"{self.config.checkpoint} has no VQ tokenizer (vq.safetensors)")
        self.needs = Needs(
            cameras=self.model.config.input_cameras,
            image_size=self.vq.config.image_size,
            state=False,
        )
        self.instruction = ""
        self.queue: list[np.ndarray] = []
        self.previous: dict[str, np.ndarray] | None = None
        self.step = 0

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode: the task's instruction, an empty queue and history."""
        self.instruction = task.problem.language
        self.queue, self.previous, self.step = [], None, 0

    def context(self, obs: dict[str, np.ndarray]) -> Context:
        """VQ codes of frames ``t-1`` and ``t`` of every input camera (``t-1 = t`` at the start)."""
        cams = self.model.config.input_cameras
        prev = self.previous or obs
        images = np.stack([prev[c] for c in cams] + [obs[c] for c in cams])
        with torch.inference_mode():
            codes = self.vq.encode(torch.from_numpy(images).to(self.config.device)).cpu()
        n = len(cams)
        return Context(self.instruction, {c: codes[[i, n + i]] for i, c in enumerate(cams)})

    def plan(self, context: Context) -> np.ndarray:
        """A ``(T, 7)`` chunk for this context."""
        return self.model.act(context).chunk

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The next action: from the queue, planning a new chunk when it is empty."""
        if not self.queue:
            chunk = np.array(self.plan(self.context(observation)), dtype=np.float64)
            chunk = np.clip(chunk, -1.0, 1.0)
            chunk[:, 6] = np.where(chunk[:, 6] > 0, 1.0, -1.0)
            self.queue = list(chunk[: max(1, self.config.execute)])
        self.previous = {c: observation[c] for c in self.model.config.input_cameras}
        self.step += 1
        return self.queue.pop(0)


class TwoCameraPolicy(_FamilyPolicy):
    """Two-Camera baseline: agent view + wrist, trained with occbench train."""

    KIND = "two_camera"


class ThreeCameraPolicy(ManualSideView, _FamilyPolicy):
    """Three-Camera baseline: agent view + wrist + a physical ring camera."""

    KIND = "three_camera"


class UniviewVLAPolicy(ManualView, _FamilyPolicy):
    """UniviewVLA: the deployed cameras plus a generated view chosen by action entropy."""

    KIND = "univiewvla"

    def __init__(self, config: PolicyConfig | None = None) -> None:
        super().__init__(config)
        views = tuple(self.model.config.aux_views)
        choice = self.config.views
        if choice not in ("auto", "full") and choice not in views:
            raise PolicyError(f"views={choice!r}: not auto, full or one of {', '.join(views)}")
        fixed = choice not in ("auto", "full")
        self.selector = ViewSelector(
            SelectionConfig(
                views=views,
                mode="fixed" if fixed else "auto",
                fixed_view=choice if fixed else None,
                interval=self.config.reselect_every,
                full=choice == "full",
            )
        )
        self.aux_tokens = (
            self.model.config.grid**2 if choice == "full" else self.model.config.compact_k
        )

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode and its selection schedule."""
        super().reset(task)
        self.selector.reset()

    def plan(self, context: Context) -> np.ndarray:
        """Generate the candidate views (all in a due round), keep the lowest-entropy one."""
        full = self.selector.config.full
        candidates = self.selector.candidates(self.step)
        preds = self.model.action_distributions(context, list(candidates), full=full)
        self.selector.update(self.step, {v: p.entropy for v, p in preds.items()})  # if due
        return preds[self.selector.current].chunk

    def episode_extra(self) -> dict[str, Any]:
        """The view chosen at each re-selection, with the entropies, and the aux-token budget."""
        return {"views": list(self.selector.history), "aux_tokens_per_view": self.aux_tokens}
