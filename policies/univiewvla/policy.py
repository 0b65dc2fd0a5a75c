"""The three reference policies as ``occbench score`` plug-ins: UniviewVLA and two baselines.

Each loads a checkpoint written by ``occbench train`` and acts from the two-frame
history (``t-1``, ``t``) of its input cameras and the task's instruction, executing
``execute`` steps of every decoded FAST chunk (gripper binarised) before planning again.
Every episode record carries ``fast_clipped``: decoded action values outside the FAST
normaliser's quantile range, clipped to it (never refused).

* ``univiewvla``: agent view + wrist. Every ``reselect_every`` steps it generates, for
  every candidate ring view, the view's 16 compact tokens and the action tokens,
  and keeps the view whose action tokens have the lowest mean entropy (``views=auto``);
  ``views=<camera>`` fixes the view (the paper's Manual row); ``views=oracle`` (entropy
  selection) or ``views=oracle:<camera>`` (fixed) is the paper's oracle: the real ring
  camera's VQ tokens stand in for generated ones (MITC's K kept tokens of the real
  frames ``t-k -> t``), so the policy needs those ring cameras rendered; the real frame
  ``t`` stands in for the generated ``t+k``, which does not exist yet when the policy
  acts. ``views=full`` and ``oracle_tokens=full`` (actions after a full 625-token view)
  are refused: the action stage never trains actions after a full view.
  Its episode records carry ``views`` (each re-selection: step, view, per-view
  entropies) and ``aux_tokens_per_view``.
* ``two_camera``: agent view + wrist, no generated view.
* ``three_camera``: agent view + wrist + a physical ring camera (its ``side_view``;
  ``side_view=manual``: each task's best fixed view, ``policies/univiewvla/manual.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np
import torch

from occbench.policies.base import Needs
from occbench.policies.registry import PolicyError
from occbench.policies.univiewvla.compression import CompactTokens, compress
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
        views: ``auto`` (entropy selection), a ring camera (fixed view), ``oracle`` or
            ``oracle:<camera>``
            (real ring-camera tokens in place of generated ones), ``manual`` (each task's
            best fixed view from its ``suite.json``: the paper's Manual row); UniviewVLA only.
        side_view: Three-Camera's physical third camera: empty (the checkpoint's),
            ``manual`` (each task's best fixed view) or a ring camera; either must be the
            side view the checkpoint was trained with (another is refused).
        oracle_tokens: with ``views=oracle``: ``compact`` (MITC's K tokens of the real
            frames ``t-k -> t``), the only one trained.
        reselect_every: policy steps between view selections (30 in the paper).
        execute: steps of each action chunk executed before planning again.
        device: ``cpu`` or ``cuda``.
        threads: torch CPU threads (0: torch's default).
    """

    checkpoint: str = ""
    views: str = "auto"
    oracle_tokens: str = "compact"
    side_view: str = ""
    reselect_every: int = 30
    execute: int = 10
    device: str = "cpu"
    threads: int = 1

    def __post_init__(self) -> None:
        if self.views == "full":
            raise PolicyError(
                "views=full: the action stage trains actions only after compact views (MITC's "
                "16 tokens), never after a full 625-token view; use views=auto or a ring camera "
                "(bench/policy_speed.py times full-view generation alone)"
            )
        if self.oracle_tokens == "full":
            raise PolicyError(
                "oracle_tokens=full: the action stage trains actions only after compact views "
                "(MITC's 16 tokens), never after a full 625-token view; use oracle_tokens=compact"
            )
        if self.oracle_tokens != "compact":
            raise PolicyError(f"oracle_tokens={self.oracle_tokens!r}: only compact is trained")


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
        self.clipped = 0

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode: the task's instruction, an empty queue and history."""
        self.instruction = task.problem.language
        self.queue, self.previous, self.step, self.clipped = [], None, 0, 0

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
        pred = self.model.act(context)
        self.clipped += pred.clipped
        return pred.chunk

    def observe(self, observation: dict[str, np.ndarray]) -> None:
        """Called with every observation before planning (the oracle encodes its views)."""

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The next action: from the queue, planning a new chunk when it is empty."""
        self.observe(observation)
        if not self.queue:
            chunk = np.array(self.plan(self.context(observation)), dtype=np.float64)
            chunk = np.clip(chunk, -1.0, 1.0)
            chunk[:, 6] = np.where(chunk[:, 6] > 0, 1.0, -1.0)
            self.queue = list(chunk[: max(1, self.config.execute)])
        self.previous = {c: observation[c] for c in self.model.config.input_cameras}
        self.step += 1
        return self.queue.pop(0)

    def episode_extra(self) -> dict[str, Any]:
        """Decoded action values the FAST normaliser clipped this episode."""
        return {"fast_clipped": self.clipped}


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
        self.oracle = choice == "oracle" or choice.startswith("oracle:")
        if self.oracle:
            choice = choice.partition(":")[2] or "auto"
        if choice != "auto" and choice not in views:
            raise PolicyError(
                f"views={self.config.views!r}: not auto, manual, oracle, oracle:<view> or one "
                f"of {', '.join(views)}"
            )
        fixed = choice != "auto"
        self.selector = ViewSelector(
            SelectionConfig(
                views=views,
                mode="fixed" if fixed else "auto",
                fixed_view=choice if fixed else None,
                interval=self.config.reselect_every,
            )
        )
        self.aux_tokens = self.model.config.compact_k
        self.real_views: tuple[str, ...] = ()
        self.history: dict[str, list[torch.Tensor]] = {}
        if self.oracle:
            self.real_views = (choice,) if fixed else views
            self.needs = replace(self.needs, cameras=(*self.needs.cameras, *self.real_views))

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode and its selection schedule."""
        super().reset(task)
        self.selector.reset()
        self.history = {v: [] for v in self.real_views}

    def observe(self, observation: dict[str, np.ndarray]) -> None:
        """The oracle keeps the VQ codes of its real views for the last ``interval`` steps."""
        if not self.oracle:
            return
        images = np.stack([observation[v] for v in self.real_views])
        with torch.inference_mode():
            codes = self.vq.encode(torch.from_numpy(images).to(self.config.device)).cpu()
        keep = self.model.config.interval + 1
        for view, c in zip(self.real_views, codes, strict=True):
            self.history[view] = [*self.history[view], c][-keep:]

    def real_tokens(self, view: str) -> CompactTokens:
        """The oracle's tokens of ``view``: MITC of its real frames ``t-k -> t`` (the
        oldest kept at the start of an episode)."""
        frames = self.history[view]
        return compress(frames[0], frames[-1], self.vq.embedding.detach().cpu(),
                        self.model.config.compact_k)  # fmt: skip

    def plan(self, context: Context) -> np.ndarray:
        """Generate the candidate views (all in a due round), keep the lowest-entropy one."""
        candidates = self.selector.candidates(self.step)
        if self.oracle:
            given = {v: self.real_tokens(v) for v in candidates}
            preds = self.model.actions_given_views(context, given)
        else:
            preds = self.model.action_distributions(context, list(candidates))
        self.selector.update(self.step, {v: p.entropy for v, p in preds.items()})  # if due
        pred = preds[self.selector.current]
        self.clipped += pred.clipped
        return pred.chunk

    def episode_extra(self) -> dict[str, Any]:
        """The view chosen at each re-selection, with the entropies, the aux-token budget,
        the clipped decodes and (oracle) that the views were real."""
        extra = {**super().episode_extra(), "views": list(self.selector.history),
                 "aux_tokens_per_view": self.aux_tokens}  # fmt: skip
        if self.oracle:
            extra["oracle"] = self.config.oracle_tokens
        return extra
