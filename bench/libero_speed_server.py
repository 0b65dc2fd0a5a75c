"""LIBERO's own env held open and timed on request (runs in the reference venv only).

    LIBERO_CONFIG_PATH=<venv>/libero-config <venv>/bin/python bench/libero_speed_server.py \
        BDDL INIT SIZE

Builds LIBERO's env twice (agent view + wrist at SIZE, and without cameras), restores
init state 0 in both, runs 20 no-op steps, prints ``ready``, then answers each line
``cams N`` / ``blind N`` on stdin with the seconds N no-op steps took. Used by
bench/libero_render_speed.py to alternate LIBERO's and occbench's timings, so both see
the same load on a shared machine. Imports nothing of occbench (numpy 1.26 here).
"""

from __future__ import annotations

import io
import os
import pickle
import sys
import time
import zipfile

os.environ.setdefault("MUJOCO_GL", "egl")

NOOP = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0]


def _make(bddl: str, size: int, cameras: bool):
    from libero.libero.envs import OffScreenRenderEnv
    from robosuite.models.bases import BASE_MAPPING, NullMount

    BASE_MAPPING.setdefault(None, NullMount)  # rpent-libero's floor robot on robosuite 1.5
    kwargs = {"bddl_file_name": bddl, "camera_heights": size, "camera_widths": size}
    if not cameras:
        kwargs.update(has_offscreen_renderer=False, use_camera_obs=False)
    return OffScreenRenderEnv(**kwargs)


def main() -> int:
    """Serve timings until stdin closes."""
    bddl, init_path, size = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with zipfile.ZipFile(init_path) as z:
        init = pickle.load(io.BytesIO(z.read("archive/data.pkl")))[0]  # noqa: S301
    envs = {}
    for name, cameras in (("cams", True), ("blind", False)):
        env = _make(bddl, size, cameras)
        env.reset()
        env.set_init_state(init)
        for _ in range(20):
            env.step(NOOP)
        envs[name] = env
    print("ready", flush=True)
    for line in sys.stdin:
        kind, n = line.split()
        env = envs[kind]
        t0 = time.perf_counter()
        for _ in range(int(n)):
            env.step(NOOP)
        print(f"{time.perf_counter() - t0:.6f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
