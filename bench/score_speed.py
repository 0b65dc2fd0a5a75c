"""Runner speed against a bare loop of the same env and policy, and worker scaling.

    .venv/bin/python bench/score_speed.py [--task scene2_bowl] [--episodes 12]

1. Runner overhead: per-episode time inside ``occbench score`` (one worker) against
   a bare in-process loop over the same episodes (reset from init state i, 10 warm-up
   steps, policy until success or max steps). Ratio = runner / bare (goal <= 1.05).
2. Scaling: wall time of the same run with 1 and 2 workers, process start included
   (goal: 2 workers >= 1.8x the throughput of 1).
3. Episodes per hour: the scripted expert with cameras off, and the same expert
   asking for agentview + wrist at 128x128.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def bare_loop(task: str, policy_name: str, episodes: int, max_steps: int) -> list[float]:
    """Seconds per episode of a plain loop, no runner."""
    from occbench.env import OccEnv
    from occbench.policies import registry
    from occbench.policies.base import TaskContext
    from occbench.rollout import WARMUP_ACTION, WARMUP_STEPS

    policy, _ = registry.build(policy_name)
    env = OccEnv(task, cameras=policy.needs.cameras, image_size=policy.needs.image_size)
    times = []
    for i in range(episodes):
        t0 = time.perf_counter()
        obs, info = env.reset(seed=i, options={"init_state": i})
        for _ in range(WARMUP_STEPS):
            obs, *_ = env.step(WARMUP_ACTION)
        policy.reset(TaskContext(task, env.problem, env.scene_view(), seed=i, init_index=i))
        for _ in range(max_steps):
            obs, _, done, _, info = env.step(policy.act(obs))
            if done:
                break
        times.append(time.perf_counter() - t0)
    env.close()
    return times


def runner(task: str, policy: str, episodes: int, workers: int) -> tuple[float, list[float]]:
    """Wall time of a whole run and the per-episode times it recorded."""
    from occbench.runner import read_records
    from occbench.score import score

    out = Path(tempfile.mkdtemp()) / "run"
    t0 = time.perf_counter()
    score(policy, tasks=[task], episodes=episodes, workers=workers, out=out, progress=False)
    wall = time.perf_counter() - t0
    per = [r.wall_s for r in read_records(out)]
    shutil.rmtree(out.parent)
    return wall, per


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
    bare = bare_loop(args.task, "scripted", args.episodes, max_steps)
    wall1, per1 = runner(args.task, "scripted", args.episodes, 1)
    res["bare_s_per_episode"] = sum(bare) / len(bare)
    res["runner_s_per_episode"] = sum(per1) / len(per1)
    res["runner_overhead_ratio"] = res["runner_s_per_episode"] / res["bare_s_per_episode"]
    wall2, _ = runner(args.task, "scripted", args.episodes, 2)
    res["wall_s_1_worker"] = wall1
    res["wall_s_2_workers"] = wall2
    res["scaling_1_to_2_workers"] = wall1 / wall2
    res["episodes_per_hour_scripted_cameras_off_2_workers"] = 3600 * args.episodes / wall2
    wall_cam, per_cam = runner(args.task, "camera_policies:ScriptedWithCameras", args.episodes, 2)
    res["episodes_per_hour_2_cameras_128_2_workers"] = 3600 * args.episodes / wall_cam
    res["s_per_episode_2_cameras_128"] = sum(per_cam) / len(per_cam)
    width = max(map(len, res))
    for k, v in res.items():
        print(f"{k:{width}s}  {v:10.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
