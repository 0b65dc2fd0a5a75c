"""Runner speed against a bare loop of the same env and policy, and worker scaling.

    .venv/bin/python bench/score_speed.py [--task scene2_bowl] [--episodes 12]

1. Runner overhead: the runner's episode code (``run_episode``: timeouts, checks,
   clipping) against a bare loop over the same episodes (reset from init state i, 10
   warm-up steps, policy until success or max steps), alternating episode by episode in
   one process. Ratio = runner / bare (goal <= 1.05).
2. Scaling: episodes/s of the worker pool with 1 and 2 workers once every worker is up
   (goal: 2 workers >= 1.8x), and the whole wall time with process start included.
3. Episodes per hour: the scripted expert with cameras off, and the same expert
   asking for agentview + wrist at 128x128.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def interleaved_overhead(task: str, episodes: int, max_steps: int) -> tuple[float, float, float]:
    """Seconds per episode: bare loop and the runner's ``run_episode``, alternating, in-process."""
    import numpy as np

    from occbench.env import OccEnv
    from occbench.eval.episode import EpisodeSpec, run_episode
    from occbench.policies.scripted import ScriptedPolicy
    from occbench.protocol import WARMUP_ACTION, WARMUP_STEPS, EpisodeContext

    env, policy = OccEnv(task, cameras=()), ScriptedPolicy()

    def bare(i: int) -> float:
        t0 = time.perf_counter()
        obs, _ = env.reset(seed=i, options={"init_state": i})
        for _ in range(WARMUP_STEPS):
            obs, *_ = env.step(WARMUP_ACTION)
        policy.reset(EpisodeContext(task, env.problem, env.scene_view(), seed=i, init_index=i))
        for _ in range(max_steps):
            obs, _, done, _, _ = env.step(policy.act(obs))
            if done:
                break
        return time.perf_counter() - t0

    def runner(i: int) -> float:
        t0 = time.perf_counter()
        run_episode(env, policy, EpisodeSpec(task, i, i, i, max_steps), on_step=lambda: None)
        return time.perf_counter() - t0

    b, r = [], []
    for i in range(episodes):
        b.append(bare(i))
        r.append(runner(i))
    env.close()
    return float(np.mean(b)), float(np.mean(r)), float(np.sum(r) / np.sum(b))


def pool_throughput(task: str, policy: str, episodes: int, workers: int) -> tuple[float, float]:
    """Episodes/s once every worker is up (from the workers-th record on), and total wall s."""
    from occbench import catalog
    from occbench.eval.episode import EpisodeSpec
    from occbench.eval.runner import LocalPool, RunSettings

    max_steps = catalog.task_info(task).max_steps
    settings = RunSettings(
        policy=policy, tasks=(task,), episodes=episodes, max_steps={task: max_steps}
    )
    specs = [EpisodeSpec(task, i, i % 50, i, max_steps) for i in range(episodes)]
    t0 = time.perf_counter()
    arrivals = [time.perf_counter() for _ in LocalPool(settings, workers, None).run(specs)]
    wall = time.perf_counter() - t0
    k = workers
    steady = (len(arrivals) - k) / (arrivals[-1] - arrivals[k - 1])
    return steady, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="scene2_bowl")
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    import occbench  # noqa: F401
    from occbench import catalog

    max_steps = catalog.task_info(args.task).max_steps
    res: dict[str, float] = {}
    bare, ours, ratio = interleaved_overhead(args.task, args.episodes, max_steps)
    res["bare_s_per_episode"] = bare
    res["runner_s_per_episode"] = ours
    res["runner_overhead_ratio"] = ratio
    one, wall1 = pool_throughput(args.task, "scripted", 3 * args.episodes, 1)
    two, wall2 = pool_throughput(args.task, "scripted", 3 * args.episodes, 2)
    res["episodes_per_s_1_worker_steady"] = one
    res["episodes_per_s_2_workers_steady"] = two
    res["scaling_1_to_2_workers_steady"] = two / one
    res["scaling_1_to_2_workers_wall_incl_start"] = wall1 / wall2
    res["episodes_per_hour_scripted_cameras_off_2_workers"] = 3600 * two
    cam, _ = pool_throughput(args.task, "camera_policies:ScriptedWithCameras", 2 * args.episodes, 2)
    res["episodes_per_hour_2_cameras_128_2_workers"] = 3600 * cam
    width = max(map(len, res))
    for k, v in res.items():
        print(f"{k:{width}s}  {v:10.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
