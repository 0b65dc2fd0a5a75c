"""occbench collect speed: the control loop with the live view on, and dataset write throughput.

    .venv/bin/python bench/collect_speed.py [--task scene2_bowl] [--episodes 2] [--json]

1. Control-loop step time (ms), paced at 20 Hz, the viser live view on with a browser-like
   websocket client attached (it receives every image): per step the device is read, the env
   stepped, both cameras rendered at 128, the view updated, the frame buffered. The scripted
   expert stands in for the operator. Goal: p99 < 50 ms, so 20 Hz holds. Also with the MCAP
   raw log on.
2. Dataset write: frames/s of ``DemoDataset.save`` (LeRobot v3.0: parquet + h264 mp4, one
   resume / save_episode / finalize per episode, journaled) for the episodes just recorded,
   against ``np.save`` of the same frames (images, state, sim_state, action) as .npy files;
   also LeRobot's PNG-staging encoder (``streaming = False``) for comparison.

The machine's load average is printed first: other jobs on a 2-core machine show in p99.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

import occbench  # noqa: F401  (GL backend before mujoco)
from occbench.collect.live import ViserView
from occbench.collect.mcap_log import SessionLog
from occbench.collect.recorder import EpisodeStart, RecordedEpisode, RecorderConfig, record_episode
from occbench.collect.session import CAMERAS, spec_for
from occbench.collectors.scripted import ScriptedDevice
from occbench.dataset.format import DemoDataset
from occbench.env import OccEnv


def _watch(url: str, stop: threading.Event, received: list[int]) -> threading.Thread:
    """A websocket client that takes every message the page's server sends, as a browser does."""
    import viser
    import websockets
    from websockets.typing import Subprotocol

    protocol = Subprotocol(f"viser-v{viser.__version__}")

    async def run() -> None:
        async with websockets.connect(url, max_size=None, subprotocols=[protocol]) as ws:
            while not stop.is_set():
                try:
                    message = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    continue
                received.append(len(message))

    thread = threading.Thread(target=lambda: asyncio.run(run()), daemon=True)
    thread.start()
    return thread


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {
        "steps": int(len(ms)),
        "p50_ms": round(float(np.percentile(ms, 50)), 2),
        "p99_ms": round(float(np.percentile(ms, 99)), 2),
        "max_ms": round(float(ms.max()), 2),
    }


def bench_loop(
    env: OccEnv, task: str, episodes: int, port: int, mcap: Path | None
) -> tuple[dict[str, float], list[RecordedEpisode]]:
    """Record ``episodes`` scripted episodes at 20 Hz with the viser view (and the MCAP log)."""
    view = ViserView(CAMERAS, port=port)
    stop = threading.Event()
    received: list[int] = []
    watcher = _watch(view.url.replace("http", "ws"), stop, received)
    log = SessionLog(mcap, CAMERAS, {"bench": "collect_speed"}) if mcap else None
    sinks = tuple(s for s in (view, log) if s is not None)
    config = RecorderConfig(realtime=True)
    eps, late = [], 0
    t0 = time.perf_counter()
    try:
        for i in range(episodes):
            ep = record_episode(
                env, ScriptedDevice(), task, EpisodeStart(init_index=i), config, sinks
            )
            eps.append(ep)
            late += ep.late_steps
    finally:
        wall = time.perf_counter() - t0
        stop.set()
        watcher.join(timeout=2)
        view.close()
        if log is not None:
            log.close()
    ms = np.concatenate([e.step_ms for e in eps])
    out = {
        **_stats(ms),
        "late_steps": late,
        "wall_s": round(wall, 2),
        "viewer_messages": len(received),
        "viewer_mb": round(sum(received) / 1e6, 2),
    }
    return out, eps


def _npy(root: Path, eps: list[RecordedEpisode]) -> float:
    t0 = time.perf_counter()
    for i, ep in enumerate(eps):
        folder = root / f"episode_{i:06d}"
        folder.mkdir(parents=True)
        for cam in CAMERAS:
            np.save(folder / f"{cam}.npy", ep.images[cam])
        for name in ("state", "sim_state", "action"):
            np.save(folder / f"{name}.npy", getattr(ep, name))
        with open(folder / "done", "wb") as f:
            os.fsync(f.fileno())
    return time.perf_counter() - t0


def _lerobot(
    root: Path, env: OccEnv, task: str, eps: list[RecordedEpisode], streaming: bool
) -> float:
    data = DemoDataset.create(root, spec_for(env, task), env.scene.model_xml)
    data.streaming = streaming
    t0 = time.perf_counter()
    for ep in eps:
        data.save(ep, "scripted")
    return time.perf_counter() - t0


def bench_write(
    env: OccEnv, task: str, eps: list[RecordedEpisode], rounds: int
) -> dict[str, float]:
    """Frames/s writing the episodes: LeRobot (streaming and PNG-staged encoders) vs np.save."""
    frames = sum(len(e) for e in eps)
    times: dict[str, list[float]] = {"lerobot": [], "lerobot_png": [], "npy": []}
    for _ in range(rounds):
        tmp = Path(tempfile.mkdtemp(prefix="collect_speed_"))
        try:
            times["lerobot"].append(_lerobot(tmp / "a", env, task, eps, streaming=True))
            times["lerobot_png"].append(_lerobot(tmp / "b", env, task, eps, streaming=False))
            times["npy"].append(_npy(tmp / "c", eps))
            sizes = {
                k: sum(p.stat().st_size for p in (tmp / d).rglob("*") if p.is_file())
                for k, d in (("lerobot", "a"), ("npy", "c"))
            }
        finally:
            shutil.rmtree(tmp)
    out: dict[str, float] = {"frames": frames, "episodes": len(eps)}
    for name, ts in times.items():
        out[f"{name}_frames_per_s"] = round(frames / float(np.median(ts)), 1)
    out["lerobot_vs_npy"] = round(out["lerobot_frames_per_s"] / out["npy_frames_per_s"], 4)
    out["lerobot_mb"] = round(sizes["lerobot"] / 1e6, 2)
    out["npy_mb"] = round(sizes["npy"] / 1e6, 2)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="scene2_bowl")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=3, help="rounds of the write benchmark")
    parser.add_argument("--port", type=int, default=8095)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")
    warnings.filterwarnings("ignore", message="Cannot enable progress bars")
    import av.logging

    av.logging.set_libav_level(av.logging.ERROR)
    result: dict[str, Any] = {
        "task": args.task,
        "load_average": os.getloadavg(),
        "cpus": os.cpu_count(),
    }
    env = OccEnv(args.task, cameras=(), sim_state=True)
    try:
        loop, eps = bench_loop(env, args.task, args.episodes, args.port, None)
        result["loop_viser"] = loop
        with tempfile.TemporaryDirectory() as tmp:
            mcap = Path(tmp) / "bench.mcap"
            result["loop_viser_mcap"], _ = bench_loop(env, args.task, 1, args.port, mcap)
            result["loop_viser_mcap"]["mcap_mb"] = round(mcap.stat().st_size / 1e6, 2)
        result["write"] = bench_write(env, args.task, eps, args.rounds)
    finally:
        env.close()
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"task {args.task}; load average {result['load_average']} on {result['cpus']} CPUs")
    for key in ("loop_viser", "loop_viser_mcap"):
        r = result[key]
        print(
            f"{key:16s} step p50 {r['p50_ms']} ms  p99 {r['p99_ms']} ms  max {r['max_ms']} ms  "
            f"({r['steps']} steps, {r['late_steps']} missed their 50 ms period; the viewer "
            f"got {r['viewer_messages']} messages, {r['viewer_mb']} MB)"
        )
    w = result["write"]
    print(
        f"write {w['frames']} frames: LeRobot {w['lerobot_frames_per_s']} frames/s "
        f"(PNG-staged encoder {w['lerobot_png_frames_per_s']}), np.save "
        f"{w['npy_frames_per_s']} frames/s; LeRobot {w['lerobot_mb']} MB vs npy {w['npy_mb']} MB"
    )


if __name__ == "__main__":
    main()
