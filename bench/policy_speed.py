"""UniviewVLA family speed on the CPU: compact against full views, and policy steps/s.

    .venv/bin/python bench/policy_speed.py --checkpoints out/experiment/ckpt \\
        --dataset out/experiment/ring/scene2_bowl [--repeats 5] [--threads 1]

1. Per-view generation latency of one trained UniviewVLA model: the 16 compact
   (MITC) tokens of a view against its full 625 tokens (``predict_view``), same model,
   same context, interleaved, medians (the paper: 6-7 s -> 0.2-0.3 s; goal >= 20x),
   both with the shared image context already prefilled (the marginal cost of one more
   candidate view) and end to end (one view, context prefill included).
2. Aux-token budget per step for the five LIBERO ring views (3125 -> 80).
3. Policy steps/s (``act`` per env step: planning every ``execute`` steps, view
   selection every 30) for two_camera, three_camera and univiewvla (auto and full),
   on real frames of a dataset episode.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

import occbench  # noqa: F401  (GL backend before mujoco)


def _frames(dataset: Path, cameras: list[str], steps: int) -> list[dict[str, np.ndarray]]:
    from occbench.policies.univiewvla.data import load_episodes

    (ep, *_) = load_episodes([dataset], cameras, progress=False)
    return [{c: ep.frames[c][min(t, len(ep) - 1)] for c in cameras} for t in range(steps)]


def bench_views(ckpt: Path, frames: list[dict], repeats: int) -> dict[str, float]:
    """Per-view latency of compact (K codes) against full (grid**2 codes) views, two ways.

    * ``marginal``: the image context already prefilled (``encode_context`` once, passed
      as ``cache=``): what one more candidate view costs a selection round (its prompt
      words, ``<view>`` and the generated codes).
    * ``end_to_end``: one view alone, the context prefill included (``predict_view``
      without a cache).

    Compact and full calls are interleaved; medians over ``repeats``.
    """
    from occbench.policies.registry import build

    policy, _ = build("univiewvla", {"checkpoint": str(ckpt)})
    model = policy.model
    policy.reset(_context())
    ctx = policy.context(frames[0])
    view = model.config.aux_views[0]
    times: dict[str, list[float]] = {}

    def clock(name: str, call) -> None:
        t0 = time.perf_counter()
        call()
        times.setdefault(name, []).append(time.perf_counter() - t0)

    model.predict_view(ctx, view)  # warm-up outside the clock
    for _ in range(repeats):
        clock("context_prefill", lambda: model.encode_context(ctx))
        shared = model.encode_context(ctx)
        for full in (False, True):
            kind = "full" if full else "compact"
            clock(f"marginal_{kind}", lambda f=full, c=shared: model.predict_view(ctx, view, f, c))
            clock(f"end_to_end_{kind}", lambda f=full: model.predict_view(ctx, view, f))
    med = {k: float(np.median(v)) for k, v in times.items()}
    n_views = len(model.config.aux_views)
    return {
        "context_tokens": shared.length,
        "context_prefill_s": med["context_prefill"],
        "view_latency_marginal_compact_s": med["marginal_compact"],
        "view_latency_marginal_full_s": med["marginal_full"],
        "speedup_marginal_compact_vs_full": med["marginal_full"] / med["marginal_compact"],
        "view_latency_end_to_end_compact_s": med["end_to_end_compact"],
        "view_latency_end_to_end_full_s": med["end_to_end_full"],
        "speedup_end_to_end_compact_vs_full": med["end_to_end_full"] / med["end_to_end_compact"],
        "aux_tokens_per_step_full": n_views * model.config.grid**2,
        "aux_tokens_per_step_compact": n_views * model.config.compact_k,
    }


def _context():
    from occbench import catalog
    from occbench.protocol import EpisodeContext

    return EpisodeContext("scene2_bowl", catalog.load("scene2_bowl"))


def bench_policy(name: str, args: dict, frames: list[dict]) -> float:
    from occbench.policies.registry import build

    policy, _ = build(name, args)
    policy.reset(_context())
    policy.act(frames[0])  # first plan (and selection round) outside the clock: warm caches
    policy.reset(_context())
    t0 = time.perf_counter()
    for obs in frames:
        policy.act({c: obs[c] for c in policy.needs.cameras})
    return len(frames) / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoints", type=Path, default=Path("out/experiment/ckpt"))
    parser.add_argument("--dataset", type=Path, default=Path("out/experiment/ring/scene2_bowl"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=90, help="policy steps per policy timed")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    frames = _frames(args.dataset, ["agentview", "wrist", "ring_120"], args.steps)
    uv = args.checkpoints / "univiewvla"
    result: dict[str, object] = {"threads": args.threads, "steps": args.steps}
    result.update(bench_views(uv, frames, args.repeats))
    rates = {}
    for name in ("two_camera", "three_camera"):
        rates[name] = bench_policy(name, {"checkpoint": str(args.checkpoints / name)}, frames)
    rates["univiewvla"] = bench_policy("univiewvla", {"checkpoint": str(uv)}, frames)
    # no univiewvla views=full rate: the policy refuses it (its actions are never trained)
    result["policy_steps_per_s"] = rates
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
