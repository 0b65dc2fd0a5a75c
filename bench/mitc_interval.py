"""MITC over real motion: zero-score filler among the K kept tokens per world-model interval,
and how much the lossy videos change the VQ codes (issue 16.1 and 16.2).

    .venv/bin/python bench/mitc_interval.py --dataset out/mitc/ring/scene8_moka \\
        [--dataset ...] [--intervals 1,2,5,10,20] [--vq-steps 400] [--threads 2] \\
        [--out bench/out/mitc_interval.json]

One small VQ-VAE (``VQConfig.tiny``, 25x25 grid) is trained here on the ring views'
frames re-rendered from the stored states (exactly what a policy sees). Then, for every
interval ``k``, every ring view and every frame ``t`` with ``t + k`` in the episode:

* ``changed``: positions whose code differs between ``t`` and ``t + k`` (MITC scores
  exactly 0 elsewhere);
* ``filler``: ``max(0, K - changed) / K``, the share of MITC's K kept tokens that are
  zero-score filler (the top rows of the grid, by the tie rule);

reported as the mean filler share, the share of (view, t) with ``changed < K`` and the
median ``changed``, on the rendered frames and on the frames decoded from the dataset's
h264 videos. Last, the code agreement between decoded and rendered frames of the same
state (share of the 625 codes equal), against the codes that motion changes over ``k``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

import occbench  # noqa: F401  (GL backend before mujoco)


def train_vq(frames: list[np.ndarray], steps: int, seed: int = 0):
    """A tiny VQ-VAE trained on ``frames`` (each ``(T, H, W, 3)``): batch 16, cosine lr."""
    from occbench.policies.univiewvla.config import TOKENIZER_LR, cosine_lr
    from occbench.policies.univiewvla.vq import VQVAE, VQConfig

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    vq = VQVAE(VQConfig.tiny())
    opt = torch.optim.AdamW(vq.parameters(), lr=TOKENIZER_LR[0], weight_decay=0.01)
    sizes = np.array([len(f) for f in frames])
    ends = np.cumsum(sizes)
    losses = []
    for s in range(steps):
        for g in opt.param_groups:
            g["lr"] = cosine_lr(s, steps, *TOKENIZER_LR)
        flat = rng.integers(ends[-1], size=16)
        which = np.searchsorted(ends, flat, side="right")
        at = flat - (ends - sizes)[which]
        images = torch.from_numpy(np.stack([frames[w][t] for w, t in zip(which, at, strict=True)]))
        loss = vq.loss(images)["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return vq.eval(), losses


@torch.inference_mode()
def encode(vq, frames: np.ndarray) -> torch.Tensor:
    """``(T, grid**2)`` codes of ``(T, H, W, 3)`` frames."""
    return torch.cat([vq.encode(torch.from_numpy(frames[i : i + 64]))
                      for i in range(0, len(frames), 64)])  # fmt: skip


def filler_stats(codes: list[torch.Tensor], k_interval: int, keep: int) -> dict[str, float]:
    """Filler share, share of steps with fewer than ``keep`` changed codes, median changed."""
    changed = []
    for c in codes:
        if len(c) > k_interval:
            changed.append((c[:-k_interval] != c[k_interval:]).sum(-1))
    n = torch.cat(changed).double()
    filler = (keep - n).clamp(min=0) / keep
    return {
        "filler_share": round(float(filler.mean()), 4),
        "steps_under_k": round(float((n < keep).double().mean()), 4),
        "median_changed": float(n.median()),
        "pairs": int(n.numel()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", type=Path, action="append", required=True)
    parser.add_argument("--intervals", default="1,2,5,10,20")
    parser.add_argument("--vq-steps", type=int, default=400)
    parser.add_argument("--k", type=int, default=16, help="MITC tokens kept per view")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("bench/out/mitc_interval.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from occbench.policies.univiewvla.data import dataset_cameras, load_episodes

    views = sorted({c for d in args.dataset for c in dataset_cameras(d)
                    if c.startswith("ring_") or c == "overhead"})  # fmt: skip
    t0 = time.perf_counter()
    rendered = load_episodes(args.dataset, views, progress=False, frames="render")
    decoded = load_episodes(args.dataset, views, progress=False, frames="video")
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    vq, losses = train_vq([f for e in rendered for f in e.frames.values()], args.vq_steps)
    t_vq = time.perf_counter() - t0
    codes = {"render": [], "video": []}
    for source, episodes in (("render", rendered), ("video", decoded)):
        for ep in episodes:
            codes[source] += [encode(vq, ep.frames[v]) for v in views]
    intervals = [int(k) for k in args.intervals.split(",")]
    result: dict[str, object] = {
        "datasets": [str(d) for d in args.dataset],
        "views": views,
        "episodes": len(rendered),
        "frames_per_view": int(sum(len(e) for e in rendered)),
        "vq": {"config": "tiny (256 codes, grid 25)", "steps": args.vq_steps,
               "first_loss": round(losses[0], 4), "seconds": round(t_vq, 1),
               "final_loss": round(float(np.mean(losses[-20:])), 4)},  # fmt: skip
        "load_seconds": round(t_load, 1),
        "k_kept": args.k,
    }
    for source in ("render", "video"):
        result[f"filler_{source}"] = {k: filler_stats(codes[source], k, args.k) for k in intervals}
    same = torch.cat([(a == b).double().mean(-1) for a, b in
                      zip(codes["render"], codes["video"], strict=True)])  # fmt: skip
    differ = torch.cat([(a != b).sum(-1) for a, b in
                        zip(codes["render"], codes["video"], strict=True)]).double()  # fmt: skip
    result["video_vs_render"] = {
        "code_agreement": round(float(same.mean()), 4),
        "code_agreement_p5": round(float(same.quantile(0.05)), 4),
        "codes_differing_median": float(differ.median()),
        "codes_differing_mean": round(float(differ.mean()), 2),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
