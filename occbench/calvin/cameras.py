"""PyBullet cameras as plain data, and the ring around CALVIN's table.

A camera is what ``p.computeViewMatrix`` / ``p.computeProjectionMatrixFOV`` take (eye,
target, up, vertical field of view, near and far) plus its image size, exactly as
CALVIN's ``StaticCamera`` builds its matrices, so CALVIN's own static camera re-renders
bit for bit.

The ring's angle convention (the paper's CALVIN azimuths, 30/216/288, read so that
every ring camera sees the tabletop, the blocks and the drawer in scenes A-D; measured
by ``occbench.calvin.visibility``, shown in ``docs/calvin_ring.png``): azimuth 0 is the
robot's side, the horizontal direction from the static camera's ``look_at`` point to
the robot's base, and azimuths grow clockwise seen from above (about world -z). The
static camera then stands at azimuth 270 (270.3 in scenes A-D). Every ring camera looks
at that point from the static camera's elevation. ``overhead`` looks straight down at
it with image-up towards the static camera. Read counter-clockwise (occbench's LIBERO
reading), 216 would stand behind the desk's back panel and see neither the tabletop nor
the blocks; with the static camera at 180, 288 would.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from occbench.calvin.errors import CalvinError
from occbench.scene.ring import PRESETS, ring_name

Vec3 = tuple[float, float, float]

RING_DISTANCE = 1.3
"""Metres from the static camera's look-at point to each ring camera."""
RING_FOV = 45.0
"""Vertical field of view of the ring cameras, degrees."""
OVERHEAD_HEIGHT = 1.4
"""Metres above the look-at point of the overhead camera."""
OVERHEAD_FOV = 45.0
CONVENTION = "OpenCV (x right, y down, z forward); pixel centres at +0.5"
RING_CONVENTION = (
    "azimuth 0 is the robot's side (the horizontal direction from the static camera's look_at "
    "to the robot's base); azimuths grow clockwise seen from above; the static camera stands "
    "at about 270; ring cameras look at the static camera's look_at from its elevation; "
    "overhead looks straight down with image-up towards the static camera"
)
"""The ring's convention in words, as ``replay.json`` records it."""


@dataclass(frozen=True)
class BulletCamera:
    """A fixed PyBullet camera.

    Attributes:
        name: the camera's name (``static``, ``ring_030``, ``overhead``).
        look_from: eye position, world frame, metres.
        look_at: the point it looks at.
        up: the up vector given to ``computeViewMatrix``.
        fov: vertical field of view, degrees.
        width: image width in pixels.
        height: image height in pixels.
        near: near clipping plane, metres.
        far: far clipping plane, metres.
    """

    name: str
    look_from: Vec3
    look_at: Vec3
    up: Vec3
    fov: float
    width: int
    height: int
    near: float = 0.01
    far: float = 10.0

    def __post_init__(self) -> None:
        if not 0.0 < self.fov < 180.0:
            raise CalvinError(f"camera {self.name!r}: fov {self.fov} not in (0, 180)")
        if self.width < 1 or self.height < 1:
            raise CalvinError(f"camera {self.name!r}: image size {self.width}x{self.height}")
        if np.linalg.norm(np.subtract(self.look_at, self.look_from)) < 1e-9:
            raise CalvinError(f"camera {self.name!r} looks at its own position")

    def view_matrix(self) -> tuple[float, ...]:
        """PyBullet's view matrix (16 floats, column-major), as CALVIN computes it."""
        from occbench.calvin.bullet import bullet

        return tuple(
            bullet().computeViewMatrix(
                cameraEyePosition=list(self.look_from),
                cameraTargetPosition=list(self.look_at),
                cameraUpVector=list(self.up),
            )
        )

    def projection_matrix(self) -> tuple[float, ...]:
        """PyBullet's projection matrix (16 floats, column-major)."""
        from occbench.calvin.bullet import bullet

        return tuple(
            bullet().computeProjectionMatrixFOV(
                fov=self.fov, aspect=self.width / self.height, nearVal=self.near, farVal=self.far
            )
        )

    def resized(self, size: int) -> BulletCamera:
        """The same view at ``size`` x ``size`` pixels."""
        d = asdict(self)
        d.update(width=size, height=size)
        return BulletCamera(**d)

    def intrinsics(self) -> np.ndarray:
        """The 3x3 pinhole matrix of the rendered image (pixel centres at +0.5)."""
        return intrinsics(self.fov, self.width, self.height)

    def extrinsics(self) -> np.ndarray:
        """World-to-camera 4x4 in OpenCV axes, in float64.

        PyBullet's view matrix is gluLookAt's (x right, y up, looking along -z), in
        float32; this is the same transform with y and z flipped, computed in float64.
        """
        eye = np.asarray(self.look_from, dtype=float)
        forward = np.asarray(self.look_at, dtype=float) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(self.up, dtype=float))
        if np.linalg.norm(right) < 1e-9:
            raise CalvinError(f"camera {self.name!r}: its up vector is along its view")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        t = np.eye(4)
        t[:3, :3] = np.stack([right, down, forward])
        t[:3, 3] = -t[:3, :3] @ eye
        return t

    def project(self, point: Sequence[float]) -> tuple[float, float, float]:
        """Pixel (u, v) of a world point in the rendered image, and its depth along the view."""
        c = self.extrinsics() @ np.append(np.asarray(point, dtype=float), 1.0)
        uvw = self.intrinsics() @ c[:3]
        return float(uvw[0] / uvw[2]), float(uvw[1] / uvw[2]), float(c[2])

    def describe(self) -> dict:
        """Plain JSON: the spec, intrinsics and extrinsics (``meta/occbench/replay.json``)."""
        return {
            **{k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()},
            "intrinsics": self.intrinsics().tolist(),
            "extrinsics": self.extrinsics().tolist(),
            "convention": CONVENTION,
        }


def intrinsics(fov: float, width: int, height: int) -> np.ndarray:
    """The 3x3 pinhole matrix of a PyBullet image with vertical field of view ``fov`` (degrees)."""
    f = 0.5 * height / math.tan(math.radians(fov) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def azimuth_zero(static: BulletCamera, robot_base: Sequence[float]) -> float:
    """Radians, world frame: azimuth 0, the horizontal direction from the static camera's
    look-at point to the robot's base."""
    d = np.subtract(robot_base[:2], static.look_at[:2])
    if math.hypot(d[0], d[1]) < 1e-9:
        raise CalvinError("the robot's base is under the static camera's look-at point")
    return math.atan2(d[1], d[0])


def world_angle(static: BulletCamera, robot_base: Sequence[float], azimuth: float) -> float:
    """Radians, world frame (counter-clockwise from +x): where azimuth ``azimuth``
    (degrees, clockwise from the robot's side) points from the look-at point."""
    return azimuth_zero(static, robot_base) - math.radians(azimuth)


def azimuth_of(static: BulletCamera, robot_base: Sequence[float], eye: Sequence[float]) -> float:
    """Degrees in [0, 360): the ring azimuth of a camera at ``eye`` (the static camera's own)."""
    d = np.subtract(eye[:2], static.look_at[:2])
    return math.degrees(azimuth_zero(static, robot_base) - math.atan2(d[1], d[0])) % 360.0


def elevation(static: BulletCamera) -> float:
    """Radians: the static camera's elevation above its look-at point."""
    d = np.subtract(static.look_from, static.look_at)
    return math.atan2(d[2], math.hypot(d[0], d[1]))


def calvin_ring(
    static: BulletCamera,
    robot_base: Sequence[float],
    preset: str | Sequence[float] = "calvin",
    size: int = 200,
    *,
    distance: float = RING_DISTANCE,
    fov: float = RING_FOV,
    overhead: bool = True,
) -> tuple[BulletCamera, ...]:
    """Ring cameras around CALVIN's table (see the module doc for the convention).

    ``preset``: ``"calvin"`` (30, 216, 288 degrees), ``"libero"`` or azimuths in degrees;
    names are occbench's (``ring_030``, ``overhead``).
    """
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise CalvinError(f"unknown ring preset {preset!r}; known: {', '.join(PRESETS)}")
        azimuths = PRESETS[preset]
    else:
        azimuths = tuple(float(a) for a in preset)
    names = [ring_name(a) for a in azimuths]
    if len(set(names)) != len(names):
        raise CalvinError(f"ring azimuths {list(azimuths)} give duplicate camera names {names}")
    if size < 1:
        raise CalvinError(f"ring image size must be positive, got {size}")
    el = elevation(static)
    target = tuple(float(v) for v in static.look_at)
    cams = []
    for azimuth, name in zip(azimuths, names, strict=True):
        a = world_angle(static, robot_base, azimuth)
        eye = (
            target[0] + distance * math.cos(el) * math.cos(a),
            target[1] + distance * math.cos(el) * math.sin(a),
            target[2] + distance * math.sin(el),
        )
        cams.append(BulletCamera(name, eye, target, (0.0, 0.0, 1.0), fov, size, size))  # type: ignore[arg-type]
    if overhead:
        eye = (target[0], target[1], target[2] + OVERHEAD_HEIGHT)
        d = np.subtract(static.look_from[:2], target[:2])
        up = (float(d[0]), float(d[1]), 0.0)  # image-up towards the static camera
        cams.append(BulletCamera("overhead", eye, target, up, OVERHEAD_FOV, size, size))  # type: ignore[arg-type]
    return tuple(cams)
