"""Ring replay speed against raw ``mujoco.Renderer``, and 1 -> 2 worker scaling, in one run.

    .venv/bin/python bench/replay_speed.py [--task scene2_bowl] [--episodes 4] [--steps 60]

1. Ring frames/s: occbench's replay render loop (``render_episode``: restore the
   state, refresh visuals, render the five LIBERO ring cameras, hash every image)
   against a bare loop on the same compiled model, states, cameras and size:
   ``mj_setState`` + ``mj_forward`` + ``mujoco.Renderer.update_scene/render`` per camera.
   Rounds are interleaved; the median ratio is reported (goal: >= 0.9).
2. Scaling: ``replay()`` of the same dataset with 1 and 2 workers (ring at 128, encoded
   into LeRobot fragments), episodes/s of the replay phase, and end to end with the join.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import occbench  # noqa: F401  (GL backend before mujoco)

RING = ("ring_060", "ring_120", "ring_240", "ring_300", "overhead")


def make_dataset(root: Path, task: str, episodes: int, steps: int) -> Path:
    from occbench.collect import scripted_demos

    scripted_demos(root, task, episodes, max_steps=steps)
    return root


def bench_frames(src: Path, size: int, rounds: int) -> dict[str, float]:
    import mujoco

    from occbench.env import STATE_SPEC
    from occbench.replay.render import RenderPlan, render_episode
    from occbench.replay.run import ReplayConfig, plan_cameras
    from occbench.replay.source import Source
    from occbench.replay.worker import Job, ReplayWorker

    source = Source(src)
    inject, _ = plan_cameras(ReplayConfig(src, src.with_name("unused")), source)
    plan = RenderPlan({c: size for c in RING})
    worker = ReplayWorker(Job(str(src), "", inject, plan, {}, False))
    env = worker.open_env()
    episode = source.episode(0)
    states = episode.states
    raw_renderer = mujoco.Renderer(env.model, height=size, width=size)
    option = env.renderer.option
    model, data = env.model, mujoco.MjData(env.model)
    ours, raw = [], []
    n = len(states) * len(RING)
    for _ in range(rounds):
        t0 = time.perf_counter()
        for s in states:
            mujoco.mj_setState(model, data, s, STATE_SPEC)
            mujoco.mj_forward(model, data)
            for cam in RING:
                raw_renderer.update_scene(data, camera=cam, scene_option=option)
                raw_renderer.render()
        raw.append(n / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        render_episode(env, states, episode.record, plan)
        ours.append(n / (time.perf_counter() - t0))
    raw_renderer.close()
    worker.close()
    return {
        "raw_ring_frames_per_s": float(np.median(raw)),
        "occbench_ring_frames_per_s": float(np.median(ours)),
        "ratio_median": float(np.median(np.asarray(ours) / np.asarray(raw))),
    }


def bench_scaling(src: Path, work: Path) -> dict[str, float]:
    from occbench.replay import ReplayConfig, replay

    out = {}
    for workers in (1, 2):
        dst = work / f"w{workers}"
        shutil.rmtree(dst, ignore_errors=True)
        t0 = time.perf_counter()
        # one encoder thread per worker in both runs: the same work per worker
        config = ReplayConfig(src, dst, workers=workers, encoder_threads=1)
        summary = replay(config, progress=False)
        total = time.perf_counter() - t0
        assert not summary.failed, summary.failed
        n = len(summary.results)
        out[f"episodes_per_s_{workers}w"] = n / summary.replay_s
        out[f"end_to_end_s_{workers}w"] = total
        out[f"join_s_{workers}w"] = summary.assemble_s
        frames = sum(r["frames"] for r in summary.results)
        out[f"frames_{workers}w"] = frames
        # steady state: each worker's seconds per episode, process start excluded
        per_episode = float(np.mean([r["seconds"] for r in summary.results]))
        out[f"steady_episodes_per_s_{workers}w"] = workers / per_episode
    out["scaling_replay_phase"] = out["episodes_per_s_2w"] / out["episodes_per_s_1w"]
    out["scaling_end_to_end"] = out["end_to_end_s_1w"] / out["end_to_end_s_2w"]
    out["scaling_steady"] = out["steady_episodes_per_s_2w"] / out["steady_episodes_per_s_1w"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="scene2_bowl")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--skip-scaling", action="store_true")
    args = parser.parse_args()
    from occbench._logging import quiet_libav

    quiet_libav()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        src = make_dataset(work / "src", args.task, args.episodes, args.steps)
        result = {"task": args.task, "size": args.size}
        result.update(bench_frames(src, args.size, args.rounds))
        if not args.skip_scaling:
            result.update(bench_scaling(src, work))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
