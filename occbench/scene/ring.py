"""The camera ring: extra workspace cameras placed around the table, as data.

The paper's convention (chosen so that its section 2 holds on scene8_moka, measured
by ``occbench certify``): azimuth 0 is the robot's side of the table (world -x, behind
the robot's base, looking over it towards the agent-view camera), and azimuths grow
counter-clockwise seen from above. The agent-view camera (world +x) sits at azimuth
180; 90 is world -y (the agent view's left), 270 world +y. A camera at azimuth ``a``
stands at ``target + radius * (cos(a + 180), sin(a + 180))``. Presets are the
paper's (appendix B): LIBERO 60/120/240/300 degrees plus overhead, CALVIN 30/216/288
plus overhead. Ring cameras are left out of the model hash, so these poses change
no init state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from occbench.scene.cameras import CameraError, CameraSpec, Vec3
from occbench.scene.index import TABLE_TOP_Z

PRESETS: dict[str, tuple[float, ...]] = {
    "libero": (60.0, 120.0, 240.0, 300.0),
    "calvin": (30.0, 216.0, 288.0),
}
WORKSPACE_CENTRE: Vec3 = (0.0, 0.0, TABLE_TOP_Z)
RING_RADIUS = 1.3
RING_HEIGHT = 1.7
RING_FOVY = 64.0
OVERHEAD_HEIGHT = 2.05
OVERHEAD_FOVY = 62.0
AZIMUTH_ZERO = 180.0
"""World angle (degrees, counter-clockwise from +x about +z) of azimuth 0: the robot's side."""


def ring_name(azimuth: float) -> str:
    """``ring_060`` for 60 degrees: three digits, rounded to the degree."""
    return f"ring_{round(azimuth) % 360:03d}"


def ring(
    preset: str | Sequence[float] = "libero",
    *,
    radius: float = RING_RADIUS,
    height: float = RING_HEIGHT,
    fovy: float = RING_FOVY,
    target: Vec3 = WORKSPACE_CENTRE,
    overhead: bool = True,
) -> tuple[CameraSpec, ...]:
    """Cameras on a circle of ``radius`` around ``target`` at ``height``, plus ``overhead``.

    ``preset`` is ``"libero"``, ``"calvin"`` or a list of azimuths in degrees.
    """
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise CameraError(f"unknown ring preset {preset!r}; known: {', '.join(PRESETS)}")
        azimuths = PRESETS[preset]
    else:
        azimuths = tuple(float(a) for a in preset)
    names = [ring_name(a) for a in azimuths]
    if len(set(names)) != len(names):
        raise CameraError(f"ring azimuths {list(azimuths)} give duplicate camera names {names}")
    cams = []
    for azimuth, name in zip(azimuths, names, strict=True):
        a = math.radians(azimuth + AZIMUTH_ZERO)
        pos = (target[0] + radius * math.cos(a), target[1] + radius * math.sin(a), height)
        cams.append(CameraSpec(name=name, pos=pos, target=target, fovy=fovy))
    if overhead:
        cams.append(
            CameraSpec(
                name="overhead",
                pos=(target[0], target[1], OVERHEAD_HEIGHT),
                target=target,
                fovy=OVERHEAD_FOVY,
            )
        )
    return tuple(cams)


def named(names: Sequence[str]) -> tuple[CameraSpec, ...]:
    """The ring cameras among ``names`` (``ring_120``: azimuth 120; ``overhead``), in order.

    Other names (``agentview``, ``wrist``) are skipped: they are part of every scene.
    This is how a policy that reads a ring camera gets it added to the env it is scored in.
    """
    out = []
    for name in names:
        if name == "overhead":
            out.extend(ring((), overhead=True))
        elif name.startswith("ring_") and name[5:].isdigit():
            out.extend(ring((float(name[5:]),), overhead=False))
    return tuple(out)


def parse_ring(text: str) -> str | tuple[float, ...]:
    """``"libero"``, ``"calvin"`` or ``"30,150,270"`` from a command line."""
    if text in PRESETS:
        return text
    try:
        degrees = tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        degrees = (math.nan,)
    if not all(math.isfinite(d) for d in degrees):
        raise CameraError(
            f"--ring must be {' or '.join(PRESETS)} or degrees like 60,120; got {text!r}"
        )
    return degrees
