"""Collision-free sampling of object poses inside BDDL regions.

Footprints are axis-aligned boxes in the table plane (a rotated footprint is
replaced by its bounding box); a pose is kept when its box overlaps no box placed
before it. Sampling draws only from the generator it is given, so a seed fixes
the layout.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from occbench.bddl import Region
from occbench.scene.errors import PlacementError

MAX_TRIES = 1000
CLEARANCE = 0.01  # metres kept free between footprints


@dataclass(frozen=True)
class Footprint:
    """A rectangle in the table plane: centre, half-extents and yaw (radians)."""

    x: float
    y: float
    hx: float
    hy: float
    yaw: float = 0.0

    def axes(self) -> np.ndarray:
        """The rectangle's two unit axes (rows)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, s], [-s, c]])

    def overlaps(self, other: Footprint, clearance: float = CLEARANCE) -> bool:
        """True when the rectangles (each grown by half the clearance) intersect."""
        d = np.array([other.x - self.x, other.y - self.y])
        a, b = self.axes(), other.axes()
        ha = np.array([self.hx, self.hy]) + clearance / 2.0
        hb = np.array([other.hx, other.hy]) + clearance / 2.0
        for axis in (*a, *b):
            ra = np.abs(a @ axis) @ ha
            rb = np.abs(b @ axis) @ hb
            if abs(d @ axis) > ra + rb:
                return False
        return True


def rotated_half_extents(hx: float, hy: float, yaw: float) -> tuple[float, float]:
    """Half-extents of the axis-aligned box around a footprint turned by ``yaw``."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return hx * c + hy * s, hx * s + hy * c


def sample_in_region(
    region: Region,
    rng: np.random.Generator,
    origin: Sequence[float] = (0.0, 0.0),
) -> tuple[float, float, float]:
    """One (x, y, yaw) drawn uniformly from a region's ranges (area-weighted) and yaw ranges."""
    ranges = np.asarray(region.ranges, dtype=float).reshape(-1, 4)
    areas = np.maximum((ranges[:, 2] - ranges[:, 0]) * (ranges[:, 3] - ranges[:, 1]), 1e-12)
    xmin, ymin, xmax, ymax = ranges[rng.choice(len(ranges), p=areas / areas.sum())]
    x = origin[0] + rng.uniform(xmin, xmax)
    y = origin[1] + rng.uniform(ymin, ymax)
    yaw = 0.0
    if region.yaw_rotation:
        lo, hi = region.yaw_rotation[rng.integers(len(region.yaw_rotation))]
        yaw = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
    return float(x), float(y), yaw


def place(
    instance: str,
    region: Region,
    half_extents: tuple[float, float],
    occupied: list[Footprint],
    rng: np.random.Generator,
    *,
    origin: Sequence[float] = (0.0, 0.0),
    use_yaw: bool = True,
    tries: int = MAX_TRIES,
) -> tuple[float, float, float]:
    """A collision-free (x, y, yaw) for ``instance``; its footprint is added to ``occupied``."""
    for _ in range(tries):
        x, y, yaw = sample_in_region(region, rng, origin)
        if not use_yaw:
            yaw = 0.0
        hx, hy = rotated_half_extents(*half_extents, yaw)
        box = Footprint(x, y, hx, hy)
        if not any(box.overlaps(o) for o in occupied):
            occupied.append(box)
            return x, y, yaw
    raise PlacementError(instance, region.key, tries)


# -- LIBERO's samplers (libero/envs/regions) -----------------------------------------


@dataclass(frozen=True)
class Disc:
    """A placed thing as LIBERO's samplers see it: centre, horizontal radius, bottom and top z."""

    x: float
    y: float
    radius: float
    z: float
    top: float

    def blocks(self, x: float, y: float, radius: float, z: float, bottom: float) -> bool:
        """LIBERO's overlap rule: discs intersect and the new one is not above this one."""
        return math.hypot(x - self.x, y - self.y) <= self.radius + radius and (
            z - self.z <= self.top - bottom
        )


def libero_quat(
    rotation: Sequence[tuple[str, float, float]], rng: np.random.Generator
) -> np.ndarray:
    """The quaternion LIBERO's object samplers write for ``rotation``.

    Each ``(axis, lo, hi)`` step draws an angle and composes ``q = step * q`` in
    robosuite's (x, y, z, w) order; LIBERO then writes those four numbers into the free
    joint as they are, so MuJoCo reads them as (w, x, y, z). The same numbers are
    returned here, so objects rest exactly as in LIBERO.
    """
    from robosuite.utils.transform_utils import quat_multiply

    q = np.array([0.0, 0.0, 0.0, 1.0])
    for axis, lo, hi in rotation:
        angle = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
        step = np.zeros(4)
        step["xyz".index(axis)] = math.sin(angle / 2.0)
        step[3] = math.cos(angle / 2.0)
        q = quat_multiply(step, q)
    return np.asarray(q, dtype=float)


def libero_region_xy(
    region: Region,
    rng: np.random.Generator,
    origin: Sequence[float],
    radius: float,
    keep_inside: bool,
) -> tuple[float, float]:
    """An (x, y) drawn as LIBERO's table samplers do: a range picked uniformly, then a point.

    ``keep_inside`` shrinks the range by the object's radius (LIBERO's
    ``ensure_object_boundary_in_range``); a range narrower than the object then draws
    from the reversed interval, as numpy does for LIBERO.
    """
    ranges = np.asarray(region.ranges, dtype=float).reshape(-1, 4)
    xmin, ymin, xmax, ymax = ranges[rng.integers(len(ranges))]
    pad = radius if keep_inside else 0.0
    x = origin[0] + rng.uniform(*sorted((xmin + pad, xmax - pad)))
    y = origin[1] + rng.uniform(*sorted((ymin + pad, ymax - pad)))
    return float(x), float(y)
