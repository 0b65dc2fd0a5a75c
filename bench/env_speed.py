"""Env speed against its raw baselines, measured in the same run (machines are noisy: ratios).

    .venv/bin/python bench/env_speed.py [--task scene2_bowl] [--steps 200] [--frames 200]

Measures, for one shipped task:
  1. env steps/s with cameras off, against robosuite's own ``step`` of the same scene;
  2. env steps/s with agentview + wrist at 128 and at 256;
  3. ms per camera frame through occbench's renderer against a raw ``mujoco.Renderer``
     on the same model, cameras and size (same visual groups);
  4. ms per 128x128 frame on one llvmpipe thread (LP_NUM_THREADS=1), occbench scene
     against robosuite's stock Lift scene, and EGL against OSMesa (each in a subprocess,
     since the GL backend is fixed at import).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

ACTIONS_SEED = 0


def _actions(n: int) -> np.ndarray:
    rng = np.random.default_rng(ACTIONS_SEED)
    a = rng.uniform(-0.3, 0.3, size=(n, 7))
    a[:, 6] = np.where(np.arange(n) % 40 < 20, -1.0, 1.0)
    return a


def _median_ratio(a: list[float], b: list[float]) -> float:
    return float(np.median(np.asarray(a) / np.asarray(b)))


def bench_steps(task: str, steps: int, rounds: int = 5) -> dict[str, float]:
    """Steps/s: robosuite's own step against occbench's, interleaved in rounds (median)."""
    from occbench.env import OccEnv

    acts = _actions(steps)
    env = OccEnv(task, cameras=())
    raw, ours = [], []
    for _ in range(rounds):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in acts:
            env.scene.step(a)
        raw.append(steps / (time.perf_counter() - t0))
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        ours.append(steps / (time.perf_counter() - t0))
    env.close()
    out = {
        "robosuite_step_per_s": float(np.median(raw)),
        "occbench_step_cameras_off_per_s": float(np.median(ours)),
        "step_cost_ratio": _median_ratio(raw, ours),  # time per occbench step / robosuite step
    }
    for size in (128, 256):
        env = OccEnv(task, image_size=size)
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        out[f"occbench_step_2cams_{size}_per_s"] = steps / (time.perf_counter() - t0)
        env.close()
    return out


def bench_frames(task: str, frames: int, size: int, rounds: int = 5) -> dict[str, float]:
    """ms/frame through occbench's renderer and a raw mujoco.Renderer, same work, interleaved."""
    import mujoco

    from occbench.env import OccEnv
    from occbench.scene.render import scene_option

    env = OccEnv(task, cameras=("agentview", "wrist"), image_size=size)
    env.reset(seed=0)
    cams = ("agentview", "wrist")
    names = ("agentview", "robot0_eye_in_hand")
    raw = mujoco.Renderer(env.model, size, size)
    opt = scene_option()
    env.render_cameras(cams)
    per_round = max(2, frames // (2 * rounds))
    ours_ms, raw_ms = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(per_round):
            env.render_cameras(cams)
        ours_ms.append((time.perf_counter() - t0) / (2 * per_round) * 1e3)
        t0 = time.perf_counter()
        for _ in range(per_round):
            for n in names:
                raw.update_scene(env.data, camera=n, scene_option=opt)
                raw.render()
        raw_ms.append((time.perf_counter() - t0) / (2 * per_round) * 1e3)
    raw.close()
    env.close()
    return {
        f"occbench_ms_per_frame_{size}": float(np.median(ours_ms)),
        f"raw_ms_per_frame_{size}": float(np.median(raw_ms)),
        f"render_cost_ratio_{size}": _median_ratio(ours_ms, raw_ms),
    }


def frame_ms_child(which: str, frames: int) -> float:
    """ms per 128x128 agentview frame of an occbench task or of robosuite's Lift."""
    import mujoco

    if which == "lift":
        import robosuite

        env = robosuite.make(
            "Lift",
            robots="Panda",
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
        )
        env.reset()
        model, data = env.sim.model._model, env.sim.data._data
        opt = mujoco.MjvOption()
    else:
        from occbench.env import OccEnv
        from occbench.scene.render import scene_option

        env = OccEnv(which, cameras=())
        env.reset(seed=0)
        model, data = env.model, env.data
        opt = scene_option()
    r = mujoco.Renderer(model, 128, 128)
    r.update_scene(data, camera="agentview", scene_option=opt)
    r.render()
    t0 = time.perf_counter()
    for _ in range(frames):
        r.update_scene(data, camera="agentview", scene_option=opt)
        r.render()
    ms = (time.perf_counter() - t0) / frames * 1e3
    r.close()
    return ms


def _subprocess_ms(which: str, frames: int, backend: str, threads: str | None) -> float | None:
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    if threads:
        env["LP_NUM_THREADS"] = threads
    cmd = [sys.executable, __file__, "--child", which, "--frames", str(frames)]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        print(
            f"  ({backend}, {which}) failed: {res.stderr.strip().splitlines()[-1:]}",
            file=sys.stderr,
        )
        return None
    return float(res.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="scene2_bowl")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--json", default=None, help="also write the numbers to this file")
    args = parser.parse_args()
    if args.child:
        import occbench  # noqa: F401  (sets the GL backend from the environment)

        print(frame_ms_child(args.child, args.frames))
        return
    import occbench  # noqa: F401

    results: dict[str, float | None] = {}
    results.update(bench_steps(args.task, args.steps))
    for size in (128, 256):
        results.update(bench_frames(args.task, args.frames, size))
    for backend in ("egl", "osmesa"):
        for which in (args.task, "lift"):
            label = "lift" if which == "lift" else "task"
            results[f"{backend}_{label}_ms_per_frame_128_1thread"] = _subprocess_ms(
                which, args.frames // 2, backend, "1"
            )
            results[f"{backend}_{label}_ms_per_frame_128_default_threads"] = _subprocess_ms(
                which, args.frames // 2, backend, None
            )
    width = max(len(k) for k in results)
    for k, v in results.items():
        print(f"{k:{width}s}  {v:10.2f}" if v is not None else f"{k:{width}s}  {'n/a':>10s}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
