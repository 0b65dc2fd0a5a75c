"""``occbench train``: the three stages of one policy of the UniviewVLA family.

* ``tokenizer``: train the VQ-VAE on every frame of every camera and fit the FAST
  tokenizer on every action chunk; the vocabulary is fitted on the instructions.
* ``world`` (the paper's Stage 1): from the two-frame history of the input cameras and
  the view-prefixed instruction, predict the next frame's 625 VQ tokens of a ring view.
* ``action`` (Stage 2): predict the 16 MITC tokens of the prompted ring view
  (``univiewvla`` only), then the FAST tokens of the action chunk.

Each stage reads the checkpoint in ``init`` (default: ``out`` itself) and writes the
whole checkpoint to ``out`` (safetensors + JSON, ``checkpoint.py``), with
``training.json`` (what was trained, on what, for how long, the losses) and
``loss_<stage>.png``. Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in
torch's ``DistributedDataParallel`` (gloo on CPU, NCCL on GPUs), the global batch is
split evenly across the ranks, each rank samples its own examples and rank 0 writes.

Every stage follows a cosine learning rate from ``lr`` at its first step to ``lr_min`` at
its last (``config.cosine_lr``; ``base``: 8e-5 to 5e-6, global batch 8, as the paper's
Appendix A). The world model predicts ``interval`` steps ahead (``t -> t+k``; the
model config keeps ``k``), and MITC compares the codes at ``t`` and ``t+k``. Action
chunks outside the FAST normaliser's quantile range are clipped; ``training.json``
counts them.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from occbench.policies.univiewvla.checkpoint import load_checkpoint, save_checkpoint
from occbench.policies.univiewvla.compression import compress
from occbench.policies.univiewvla.config import (
    DEFAULT_INTERVAL,
    TOKENIZER_LR,
    TrainConfig,
    cosine_lr,
)
from occbench.policies.univiewvla.data import (
    Episode,
    action_chunk,
    all_chunks,
    codes_key,
    dataset_cameras,
    encode_episodes,
    load_codes,
    load_episodes,
    save_codes,
)
from occbench.policies.univiewvla.errors import UniviewVLAError
from occbench.policies.univiewvla.fast import FASTConfig, FASTTokenizer
from occbench.policies.univiewvla.model import UniviewVLA, UniviewVLAConfig
from occbench.policies.univiewvla.sequence import ActionExample, Context, WorldExample
from occbench.policies.univiewvla.vocab import Vocabulary
from occbench.policies.univiewvla.vq import VQVAE, VQConfig
from occbench.progress import tqdm

TRAINING_FILE = "training.json"


@dataclass
class TrainResult:
    """What a stage did.

    Attributes:
        out: the checkpoint folder (written by rank 0).
        losses: the loss of every step (this rank's).
        lrs: the learning rate of every step.
        seconds: wall time of the optimisation.
        steps_per_s: optimiser steps per second.
        digest: sha256 of the trained weights (equal on every rank after DDP).
    """

    out: Path
    losses: list[float] = field(default_factory=list)
    lrs: list[float] = field(default_factory=list)
    seconds: float = 0.0
    steps_per_s: float = 0.0
    digest: str = ""


# -- distributed ---------------------------------------------------------------------------


def _distributed(device: str) -> tuple[int, int]:
    """(rank, world size); joins the process group when launched by torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
    return dist.get_rank(), world


def _wrap(module: nn.Module, world: int, device: str) -> nn.Module:
    if world <= 1:
        return module
    from torch.nn.parallel import DistributedDataParallel

    ids = [torch.device(device).index or 0] if device.startswith("cuda") else None
    return DistributedDataParallel(module, device_ids=ids)


class _VQLoss(nn.Module):
    """The VQ-VAE's loss as a forward pass (what DistributedDataParallel wraps)."""

    def __init__(self, vq: VQVAE) -> None:
        super().__init__()
        self.vq = vq

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.vq.loss(images)["loss"]


def weights_digest(*modules: nn.Module) -> str:
    """sha256 of the modules' weights, in state-dict order."""
    import hashlib

    h = hashlib.sha256()
    for m in modules:
        for k, v in m.state_dict().items():
            h.update(k.encode())
            h.update(v.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


# -- examples ------------------------------------------------------------------------------


def _context(ep: Episode, t: int, cameras: Sequence[str]) -> Context:
    prev = max(t - 1, 0)
    return Context(ep.instruction, {c: ep.codes[c][[prev, t]] for c in cameras})


@dataclass
class ClipCount:
    """Action chunks the FAST normaliser clipped while a stage sampled its examples.

    Attributes:
        chunks: chunks encoded.
        clipped_chunks: chunks with at least one value outside the quantile range.
        clipped_values: values clipped.
    """

    chunks: int = 0
    clipped_chunks: int = 0
    clipped_values: int = 0

    def add(self, clipped: int) -> None:
        """Count one chunk with ``clipped`` values clipped."""
        self.chunks += 1
        self.clipped_chunks += int(clipped > 0)
        self.clipped_values += clipped


def next_index(ep: Episode, t: int, interval: int) -> int:
    """The world model's "next" frame of ``t``: ``t + interval``, the last frame past the end."""
    return min(t + interval, len(ep) - 1)


def world_examples(
    episodes: Sequence[Episode], model: UniviewVLA, n: int, rng: np.random.Generator
) -> list[WorldExample]:
    """``n`` random Stage-1 examples: a frame, a ring view, that view ``interval`` steps on."""
    cams, views = model.config.input_cameras, model.config.aux_views
    out = []
    for _ in range(n):
        ep = episodes[rng.integers(len(episodes))]
        t = int(rng.integers(max(len(ep) - 1, 1)))
        view = views[rng.integers(len(views))]
        nxt = next_index(ep, t, model.config.interval)
        out.append(WorldExample(_context(ep, t, cams), view, ep.codes[view][nxt]))
    return out


def action_examples(
    episodes: Sequence[Episode],
    model: UniviewVLA,
    embedding: torch.Tensor,
    n: int,
    rng: np.random.Generator,
    clips: ClipCount | None = None,
) -> list[ActionExample]:
    """``n`` random Stage-2 examples: the chunk's FAST ids (and a view's MITC tokens of
    ``t -> t+interval``); ``clips`` counts the chunks the FAST normaliser clipped."""
    cfg = model.config
    out = []
    for _ in range(n):
        ep = episodes[rng.integers(len(episodes))]
        t = int(rng.integers(len(ep)))
        chunk = action_chunk(ep.actions, t, model.fast.config.horizon)
        if clips is not None:
            clips.add(model.fast.clipped_values(chunk))
        ids = model.fast.encode(chunk)
        ctx = _context(ep, t, cfg.input_cameras)
        if not cfg.generated_aux:
            out.append(ActionExample(ctx, ids))
            continue
        view = cfg.aux_views[rng.integers(len(cfg.aux_views))]
        nxt = next_index(ep, t, cfg.interval)
        compact = compress(ep.codes[view][t], ep.codes[view][nxt], embedding, cfg.compact_k)
        out.append(ActionExample(ctx, ids, view=view, compact=compact))
    return out


# -- stages --------------------------------------------------------------------------------


def _views(config: TrainConfig) -> tuple[str, ...]:
    if config.views is not None:
        return tuple(config.views)
    common = set.intersection(*(set(dataset_cameras(d)) for d in config.datasets))
    ring = [v for v in sorted(common) if v.startswith("ring_")] + ["overhead"] * (
        "overhead" in common
    )
    views = tuple(ring)
    if not views:
        raise UniviewVLAError(
            "the datasets have no ring cameras: run `occbench replay DATASET --cameras ring` first"
        )
    return views


MANUAL = "manual"
"""``--side-view manual``: three_camera's side slot fed, per task, its best fixed view."""


def side_plan(config: TrainConfig) -> tuple[dict[str, str], dict[str, str]]:
    """Three-Camera's side view per task and per dataset: ``({task id: camera},
    {resolved dataset folder: camera})``; empty unless ``--side-view manual``.

    Each dataset's task is its recorded id (``occlusion/<stem>`` or a bare stem, so the
    look decides), its camera the best fixed view its look's ``suite.json`` records.
    """
    if config.policy != "three_camera" or config.side_view != MANUAL:
        return {}, {}
    from occbench import catalog
    from occbench.best_view import BestViewError, best_view
    from occbench.dataset import sidecar

    by_task: dict[str, str] = {}
    by_root: dict[str, str] = {}
    for root in config.datasets:
        task = catalog.canonical_id(sidecar.read_spec(Path(root)).task_id)
        try:
            camera = best_view(task)
        except BestViewError as exc:
            raise UniviewVLAError(f"--side-view manual: {exc}") from None
        by_task[task] = camera
        by_root[str(Path(root).resolve())] = camera
    return by_task, by_root


def _feed_side(episodes: Sequence[Episode], by_root: dict[str, str]) -> None:
    """Give each episode the side slot's codes: its task's best view's (no copy)."""
    for ep in episodes:
        root = str(Path(ep.source.rsplit("#", 1)[0]).resolve())
        ep.codes[MANUAL] = ep.codes[by_root[root]]


def _side_of(cfg: UniviewVLAConfig) -> tuple[object, ...]:
    """What three_camera's side slot is fed (nothing for the other policies)."""
    return (cfg.side_view, cfg.side_views) if cfg.view_inputs == "three_camera" else ()


def _model_config(
    config: TrainConfig,
    views: tuple[str, ...],
    grid: int,
    interval: int,
    side_views: dict[str, str] | None = None,
) -> UniviewVLAConfig:
    preset = UniviewVLAConfig.tiny if config.size == "tiny" else UniviewVLAConfig.base
    return preset(view_inputs=config.policy, side_view=config.side_view, aux_views=views,
                  grid=grid, interval=interval,
                  side_views=tuple(sorted((side_views or {}).items())))  # fmt: skip


def _optimise(
    name: str,
    steps: int,
    params: list[nn.Parameter],
    step_loss: Callable[[int], torch.Tensor],
    lrs: tuple[float, float],
    show: bool,
) -> tuple[list[float], list[float], float]:
    """AdamW over ``steps`` with the cosine schedule ``lrs`` (first, last): (losses, learning
    rates, seconds)."""
    opt = torch.optim.AdamW(params, lr=lrs[0], weight_decay=0.01)
    losses: list[float] = []
    used: list[float] = []
    started = time.perf_counter()
    with tqdm(total=steps, desc=f"train {name}", unit="step", disable=not show) as bar:
        for s in range(steps):
            lr = cosine_lr(s, steps, *lrs)
            for group in opt.param_groups:
                group["lr"] = lr
            loss = step_loss(s)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            losses.append(float(loss.detach()))
            used.append(lr)
            bar.set_postfix(loss=f"{losses[-1]:.3f}", refresh=False)
            bar.update()
    return losses, used, time.perf_counter() - started


def train(config: TrainConfig, progress: bool = True) -> TrainResult:
    """Run one stage (see the module doc); returns what it did."""
    if config.threads:
        torch.set_num_threads(config.threads)
    rank, world = _distributed(config.device)
    batch = config.rank_batch(world)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng([config.seed, rank])
    show = progress and rank == 0
    out = Path(config.out)
    views = _views(config)
    if config.stage == "tokenizer":
        model, vq = None, None
    else:
        init = Path(config.init or out)
        ckpt = load_checkpoint(init, config.device)
        if ckpt.vq is None:
            raise UniviewVLAError(f"{init} has no VQ tokenizer: run --stage tokenizer first")
        model, vq = ckpt.model, ckpt.vq
        if config.interval is not None and config.interval != model.config.interval:
            if config.stage == "action" or model.config.view_inputs == config.policy:
                raise UniviewVLAError(
                    f"{init} predicts t -> t+{model.config.interval}, not --interval "
                    f"{config.interval}; the interval is chosen when the model is made "
                    "(--stage tokenizer, or --stage world for another policy)"
                )
    interval = config.interval or (DEFAULT_INTERVAL if model is None else model.config.interval)
    side_by_task, side_by_root = side_plan(config)
    if side_by_task:
        side = tuple(sorted(set(side_by_task.values())))
    else:
        side = (config.side_view,) if config.policy == "three_camera" else ()
    cameras = tuple(dict.fromkeys(("agentview", "wrist", *views, *side)))
    device = config.device
    cached = None
    if config.codes_cache is not None and vq is not None:
        key = codes_key(config.datasets, cameras, weights_digest(vq), config.frames)
        cached = Path(config.codes_cache) / f"codes-{key}.safetensors"
    if cached is not None and cached.is_file():
        episodes = load_codes(cached)
    else:
        episodes = load_episodes(config.datasets, cameras, progress=show, frames=config.frames)

    clips = ClipCount()
    if config.stage == "tokenizer":
        vq_config = (VQConfig.tiny if config.size == "tiny" else VQConfig.base)()
        vq = VQVAE(vq_config).to(device)
        videos = [f for e in episodes for f in e.frames.values()]  # no copy: sampled in place
        sizes = np.array([len(v) for v in videos])
        net = _wrap(_VQLoss(vq), world, device)

        def vq_step(_: int) -> torch.Tensor:
            flat = rng.integers(sizes.sum(), size=max(batch, 16))
            which = np.searchsorted(np.cumsum(sizes), flat, side="right")
            at = flat - (np.cumsum(sizes) - sizes)[which]
            images = np.stack([videos[w][t] for w, t in zip(which, at, strict=True)])
            return net(torch.from_numpy(images).to(device))

        losses, lrs, seconds = _optimise("tokenizer", config.n_steps, list(vq.parameters()),
                                         vq_step, TOKENIZER_LR, show)  # fmt: skip
        fast = FASTTokenizer(FASTConfig(vocab_size=256 if config.size == "tiny" else 1024))
        fast.fit(all_chunks(episodes, fast.config.horizon))
        vocab = Vocabulary.fit(
            {e.instruction for e in episodes}, views,
            vq_config.codebook_size, vq_config.tokens, fast.vocab_size,
        )  # fmt: skip
        model_config = _model_config(config, views, vq_config.grid, interval, side_by_task)
        model = UniviewVLA(model_config, vocab, fast).to(device)
        if config.codes_cache is not None and rank == 0:  # the next stages start from codes
            vq.eval()
            encode_episodes(episodes, vq, progress=show)
            key = codes_key(config.datasets, cameras, weights_digest(vq), config.frames)
            save_codes(episodes, Path(config.codes_cache) / f"codes-{key}.safetensors")
    else:
        assert model is not None and vq is not None
        wanted = _model_config(
            config, tuple(model.config.aux_views), vq.config.grid, interval, side_by_task
        )
        if model.config.view_inputs != config.policy:  # the tokenizer, another policy's model
            if config.stage == "action":
                raise UniviewVLAError(
                    f"{config.init or out} holds a {model.config.view_inputs} model; "
                    f"train --stage world for {config.policy} first"
                )
            model = UniviewVLA(wanted, model.vocab, model.fast).to(device)
        elif _side_of(model.config) != _side_of(wanted):  # three_camera's side view changed
            if config.stage == "action":
                raise UniviewVLAError(
                    f"{config.init or out} was trained with side view "
                    f"{model.config.side_view} {dict(model.config.side_views) or ''}, not "
                    f"{config.side_view} {side_by_task or ''}: train --stage world with it first"
                )
            model = UniviewVLA(wanted, model.vocab, model.fast).to(device)
        if not all(ep.codes for ep in episodes):
            encode_episodes(episodes, vq, progress=show)
            for ep in episodes:
                ep.frames.clear()  # the stages read codes only
            if cached is not None and rank == 0:
                save_codes(episodes, cached)
        if side_by_root:
            _feed_side(episodes, side_by_root)  # after the cache: it keeps real cameras only
        embedding = vq.embedding.detach().cpu()
        model.train()
        net = _wrap(model.transformer, world, device)

        def model_step(_: int) -> torch.Tensor:
            if config.stage == "world":
                rows = model.world_batch(world_examples(episodes, model, batch, rng))
            else:
                examples = action_examples(episodes, model, embedding, batch, rng, clips)
                rows = model.action_batch(examples)
            return model.loss(rows.to(device), net)

        losses, lrs, seconds = _optimise(config.stage, config.n_steps,
                                         list(model.transformer.parameters()), model_step,
                                         config.learning_rates, show)  # fmt: skip
        model.eval()
    result = TrainResult(out, losses, lrs, seconds, len(losses) / max(seconds, 1e-9),
                         weights_digest(model.transformer, vq))  # fmt: skip
    if rank == 0:
        _write(config, result, model, vq, episodes, views, world, clips)
    if world > 1:
        import torch.distributed as dist

        dist.barrier()
    return result


def _write(
    config: TrainConfig,
    result: TrainResult,
    model: UniviewVLA,
    vq: VQVAE,
    episodes: Sequence[Episode],
    views: tuple[str, ...],
    world: int,
    clips: ClipCount,
) -> None:
    from occbench.policies.univiewvla.plots import loss_curve

    out = Path(config.out)
    init = Path(config.init or out)
    previous: dict[str, Any] = {}
    if config.stage != "tokenizer" and (init / TRAINING_FILE).is_file():
        previous = json.loads((init / TRAINING_FILE).read_text())
    save_checkpoint(out, model, vq)
    stages = dict(previous.get("stages", {}))
    stages[config.stage] = {
        "steps": len(result.losses),
        "seconds": round(result.seconds, 2),
        "steps_per_s": round(result.steps_per_s, 3),
        "first_loss": result.losses[0] if result.losses else None,
        "final_loss": float(np.mean(result.losses[-10:])) if result.losses else None,
        "processes": world,
        "global_batch": config.global_batch,
        "batch_per_process": config.global_batch // world,
        "lr": _schedule(result.lrs),
        "settings": json.loads(json.dumps(asdict(config), default=str)),
    }
    if config.stage == "tokenizer":
        stages[config.stage]["fast_fit_clipped"] = model.fast.fit_clipped
    if config.stage == "action":  # rank 0's examples
        stages[config.stage]["fast_clipped"] = asdict(clips)
    info = {
        "policy": config.policy,
        "views": list(views),
        "side_view": model.config.side_view if config.policy == "three_camera" else None,
        "side_views": dict(model.config.side_views),
        "interval": model.config.interval,
        "datasets": [str(d) for d in config.datasets],
        "episodes": len(episodes),
        "frames": int(sum(len(e) for e in episodes)),
        "stages": stages,
    }
    (out / TRAINING_FILE).write_text(json.dumps(info, indent=2) + "\n")
    loss_curve(result.losses, out / f"loss_{config.stage}.png", f"{config.policy}: {config.stage}")


def _schedule(lrs: Sequence[float]) -> dict[str, float] | None:
    """The learning rate at the first, middle and last step."""
    if not lrs:
        return None
    return {"first": lrs[0], "middle": lrs[(len(lrs) - 1) // 2], "last": lrs[-1]}
