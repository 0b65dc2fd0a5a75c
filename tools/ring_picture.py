"""Draw the camera ring seen from above: each camera's position and horizontal frustum.

    python tools/ring_picture.py [--task scene8_moka] [--out docs/ring.png]

The agent view, LIBERO's ring (60/120/240/300 and overhead) and CALVIN's azimuths
(30/216/288, dashed, drawn around occbench's table as the convention would place
them), the robot's base and, with ``--task``, the task's objects at init state 0
(the critical cue in magenta).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import occbench  # noqa: F401  (picks the GL backend before mujoco)
from occbench.scene.cameras import AGENTVIEW
from occbench.scene.ring import AZIMUTH_ZERO, RING_RADIUS, ring


def _frustum(ax, pos, forward, fov_deg, colour, label, ls="-"):  # type: ignore[no-untyped-def]
    """A camera's horizontal field of view as a wedge from its position, in the xy plane."""
    f = np.asarray(forward[:2], dtype=float)
    f /= np.linalg.norm(f)
    half = math.radians(fov_deg) / 2.0
    reach = 1.9
    for s in (-1, 1):
        c, sn = math.cos(s * half), math.sin(s * half)
        d = np.array([c * f[0] - sn * f[1], sn * f[0] + c * f[1]])
        ax.plot([pos[0], pos[0] + reach * d[0]], [pos[1], pos[1] + reach * d[1]],
                color=colour, lw=0.8, ls=ls, alpha=0.7)  # fmt: skip
    ax.plot(*pos[:2], "o", color=colour, ms=6)
    ax.annotate(label, pos[:2], textcoords="offset points", xytext=(6, 6), fontsize=8,
                color=colour)  # fmt: skip


def _objects(ax, task: str) -> None:  # type: ignore[no-untyped-def]
    from occbench.env import OccEnv
    from occbench.scene.visibility import targets_of

    env = OccEnv(task, cameras=())
    env.reset(options={"init_state": 0})
    critical, _ = targets_of(env)
    for inst in env.scene.index.instances.values():
        if inst.name.endswith("table"):
            continue
        p = env.data.xpos[inst.root_body]
        ax.plot(p[0], p[1], "s", color="0.3", ms=5)
        ax.annotate(inst.name, p[:2], textcoords="offset points", xytext=(4, -9), fontsize=6)
    for g in critical.geoms:
        p = env.data.geom_xpos[g]
        ax.plot(p[0], p[1], "*", color="magenta", ms=9)
    ax.annotate(f"cue: {critical.name}", env.data.geom_xpos[critical.geoms[0]][:2],
                textcoords="offset points", xytext=(4, 6), fontsize=7, color="magenta")  # fmt: skip
    env.close()


def main(argv: list[str] | None = None) -> int:
    """Write the top view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="scene8_moka")
    ap.add_argument("--out", default="docs/ring.png")
    args = ap.parse_args(argv)

    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    ax.add_patch(plt.Rectangle((-0.5, -0.6), 1.0, 1.2, color="wheat", alpha=0.6, zorder=0))
    ax.plot(-0.66, 0.0, "D", color="0.2", ms=10)
    ax.annotate("robot base", (-0.66, 0.0), textcoords="offset points", xytext=(-30, -16),
                fontsize=8)  # fmt: skip
    rot = AGENTVIEW.rotation
    _frustum(ax, AGENTVIEW.pos, -rot[:, 2], AGENTVIEW.fovy, "black", "agentview (az 180)")
    for cam in ring("libero"):
        if cam.name == "overhead":
            ax.plot(*cam.pos[:2], "^", color="C2", ms=8)
            ax.annotate("overhead", cam.pos[:2], textcoords="offset points", xytext=(6, -12),
                        fontsize=8, color="C2")  # fmt: skip
            continue
        fwd = np.asarray(cam.target) - np.asarray(cam.pos)
        _frustum(ax, cam.pos, fwd, cam.fovy, "C0", cam.name)
    for az in (30.0, 216.0, 288.0):
        a = math.radians(az + AZIMUTH_ZERO)
        pos = np.array([RING_RADIUS * math.cos(a), RING_RADIUS * math.sin(a), 0.0])
        ax.plot(*pos[:2], "o", color="C1", ms=5, mfc="none")
        ax.annotate(f"calvin {az:g}", pos[:2], textcoords="offset points", xytext=(6, -12),
                    fontsize=7, color="C1")  # fmt: skip
    if args.task:
        _objects(ax, args.task)
    arc = np.radians(np.linspace(AZIMUTH_ZERO, AZIMUTH_ZERO + 45.0, 30))
    ax.plot(1.55 * np.cos(arc), 1.55 * np.sin(arc), color="0.4", lw=1.0)
    ax.annotate("", xy=(1.55 * np.cos(arc[-1]), 1.55 * np.sin(arc[-1])),
                xytext=(1.55 * np.cos(arc[-3]), 1.55 * np.sin(arc[-3])),
                arrowprops={"arrowstyle": "->", "color": "0.4"})  # fmt: skip
    ax.text(-1.75, 0.05, "az 0", fontsize=8, color="0.3")
    ax.text(-0.7, -1.75, "azimuth 0 = robot's side (-x), counter-clockwise seen from above",
            fontsize=8, color="0.3")  # fmt: skip
    ax.set_xlim(-1.8, 1.8)
    ax.set_ylim(-1.85, 1.8)
    ax.set_aspect("equal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")
    ax.set_title(f"occbench's camera ring, top view ({args.task} at init state 0)", fontsize=10)
    ax.grid(alpha=0.2)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
