"""Scrubbing speed of ``occbench view DATASET`` with a connected client, against its baselines.

    .venv/bin/python bench/view_scrub.py [--task scene2_bowl] [--steps 120] [--rounds 3]

A scripted episode is recorded into a LeRobot dataset, opened in ``DatasetViewer``
and scrubbed frame by frame while a websocket client (viser's protocol) is connected
and reads every message, as a browser tab would. Reported per frame, same frames,
rounds interleaved:

- ``raw``: the state restore alone (``env.set_state``: ``mj_setState`` + ``mj_forward``),
  the least any state viewer does;
- ``scrub``: ``DatasetViewer.show_frame`` (restore, send the bodies that moved, the
  two recorded video frames, the sub-goals);
- ``redraw``: what a viewer that re-sends the scene each frame costs (every shown geom
  added again), the thing ``scrub`` avoids.

Goal: ``scrub`` at 20 frames/s or more (the recording rate).

``--browser``: also load the page in headless Chromium (software WebGL) and count the
page's drawn frames (``requestAnimationFrame``) and the body poses it received, for 5 s
idle and 5 s while the episode plays at 20 frames/s: whether the browser itself keeps up.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import occbench  # noqa: F401  (GL backend before mujoco)


def make_dataset(root: Path, task: str, steps: int) -> Path:
    from occbench.collect import CollectConfig, collect

    collect(
        CollectConfig(
            task=task,
            out=root,
            device="scripted",
            episodes=1,
            view="none",
            max_steps=steps,
            keep_timeouts=True,
        )
    )
    return root


class Reader(threading.Thread):
    """A viser client that reads and counts every message, as a browser tab does."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        import viser
        from websockets.sync.client import connect

        self.ws = connect(url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None)
        self.messages = 0
        self.bytes = 0
        self.closed = False

    def run(self) -> None:
        try:
            for message in self.ws:
                self.messages += 1
                self.bytes += len(message)
        except Exception:  # noqa: BLE001  (the server stopped)
            self.closed = True

    def settle(self, quiet_s: float = 0.3) -> None:
        """Wait until no message arrived for ``quiet_s``."""
        last = -1
        while last != self.messages:
            last = self.messages
            time.sleep(quiet_s)


COUNT_FRAMES = """
window.__frames = 0;
(function tick() { window.__frames += 1; requestAnimationFrame(tick); })();
"""


def browser_rates(viewer, steps: int) -> dict:
    """The page's drawn frames/s in headless Chromium, idle and while playing at 20 frames/s."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "browser"))
    from chromium import Chromium, find_chromium

    binary = find_chromium()
    if binary is None:
        return {"skipped": "chromium is not installed (make system-deps-test)"}
    chromium = Chromium(binary)
    try:
        chromium.goto(viewer.url)
        while not viewer.server.get_clients():
            time.sleep(0.1)
        time.sleep(20.0)  # the page fades in and uploads the meshes
        chromium.eval(COUNT_FRAMES)

        def rate(seconds: float, play: bool) -> float:
            start = chromium.eval("window.__frames")
            t0 = time.monotonic()
            frame = 0
            while time.monotonic() - t0 < seconds:
                if play:
                    viewer.show_frame(frame % steps)
                    frame += 1
                time.sleep(1.0 / 20 if play else 0.05)
            return (chromium.eval("window.__frames") - start) / (time.monotonic() - t0)

        idle = rate(5.0, play=False)
        playing = rate(5.0, play=True)
        return {
            "drawn_frames_per_s_idle": round(idle, 1),
            "drawn_frames_per_s_playing": round(playing, 1),
        }
    finally:
        chromium.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="scene2_bowl")
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--port", type=int, default=8390)
    parser.add_argument("--browser", action="store_true", help="measure in headless Chromium too")
    args = parser.parse_args()

    from occbench.view.dataset import DatasetViewer
    from occbench.view.scene3d import SceneDrawing

    tmp = Path(tempfile.mkdtemp(prefix="occbench_view_bench_"))
    try:
        make_dataset(tmp / "data", args.task, args.steps)
        viewer = DatasetViewer(tmp / "data", port=args.port)
        reader = Reader(f"ws://127.0.0.1:{viewer.server.get_port()}")
        reader.start()
        reader.settle()
        initial = reader.bytes
        env, states = viewer.env, viewer.states
        n = len(states)
        times: dict[str, list[float]] = {"raw": [], "scrub": [], "redraw": []}
        sent = {"scrub": 0}
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            for s in states:
                env.set_state(s)
            times["raw"].append((time.perf_counter() - t0) / n)

            b0 = reader.bytes
            t0 = time.perf_counter()
            for f in range(n):
                viewer.show_frame(f)
            times["scrub"].append((time.perf_counter() - t0) / n)
            reader.settle(0.1)
            sent["scrub"] = (reader.bytes - b0) // n

            frames = min(n, 10)
            t0 = time.perf_counter()
            for f in range(frames):
                env.set_state(states[f])
                drawing = SceneDrawing(viewer.server, env.model, root="/redraw")
                drawing.update(env.data, force=True)
                drawing.remove()
            times["redraw"].append((time.perf_counter() - t0) / frames)
            reader.settle(0.1)
        browser = browser_rates(viewer, args.steps) if args.browser else None
        viewer.close()
        med = {k: float(np.median(v)) for k, v in times.items()}
        result = {
            "task": args.task,
            "frames": n,
            "rounds": args.rounds,
            "ms_per_frame": {k: round(v * 1000, 2) for k, v in med.items()},
            "frames_per_s": {k: round(1.0 / v, 1) for k, v in med.items()},
            "scrub_vs_raw": round(med["raw"] / med["scrub"], 3),
            "scrub_vs_redraw": round(med["redraw"] / med["scrub"], 1),
            "bytes_per_scrubbed_frame": int(sent["scrub"]),
            "initial_page_bytes": int(initial),
            "bodies_moving": int(len(viewer.drawing.moving)),
            "geoms_drawn": len(viewer.drawing.geom_handles),
            "client_messages": reader.messages,
            "goal_20fps_met": bool(1.0 / med["scrub"] >= 20.0),
        }
        if browser is not None:
            result["browser"] = browser
        print(json.dumps(result, indent=2))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
