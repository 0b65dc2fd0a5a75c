"""Cameras as plain data: a frozen spec, its MJCF element, its intrinsics and extrinsics.

MuJoCo cameras look along their local -z with +y up. A spec gives either a
look-at target (the quaternion is derived) or the quaternion itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.etree import ElementTree as ET

import numpy as np

from occbench.scene.errors import CameraError

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class CameraSpec:
    """A fixed camera in world coordinates.

    Attributes:
        name: MuJoCo camera name (``agentview``, ``ring_060``, ``overhead``...).
        pos: position in metres, world frame.
        target: the point it looks at; exclusive with ``quat``.
        quat: orientation as a (w, x, y, z) quaternion; exclusive with ``target``.
        fovy: vertical field of view in degrees.
        up: world direction that should appear up in the image when ``target`` is
            used (ignored for straight-down views, which use +x... see ``look_at``).
    """

    name: str
    pos: Vec3
    target: Vec3 | None = None
    quat: Quat | None = None
    fovy: float = 45.0
    up: Vec3 = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if (self.target is None) == (self.quat is None):
            raise CameraError(f"camera {self.name!r}: give exactly one of target or quat")
        if not 0.0 < self.fovy < 180.0:
            raise CameraError(f"camera {self.name!r}: fovy {self.fovy} not in (0, 180)")

    @property
    def quat_wxyz(self) -> Quat:
        """The orientation, derived from the target when one is given."""
        if self.quat is not None:
            q = np.asarray(self.quat, dtype=float)
            q = q / np.linalg.norm(q)
            return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        return look_at(self.pos, self.target, self.up)  # type: ignore[arg-type]

    @property
    def rotation(self) -> np.ndarray:
        """Camera-to-world rotation matrix (columns: camera x, y, z in world)."""
        return quat_to_mat(self.quat_wxyz)

    def mjcf(self) -> ET.Element:
        """The ``<camera>`` element to add under ``<worldbody>``."""
        return ET.Element(
            "camera",
            attrib={
                "name": self.name,
                "mode": "fixed",
                "pos": " ".join(repr(float(v)) for v in self.pos),
                "quat": " ".join(repr(v) for v in self.quat_wxyz),
                "fovy": repr(float(self.fovy)),
            },
        )

    def intrinsics(self, width: int, height: int) -> np.ndarray:
        """The 3x3 pinhole matrix for an image of this size (pixel centres at +0.5)."""
        return intrinsics(self.fovy, width, height)

    def extrinsics(self) -> np.ndarray:
        """The 4x4 world-to-camera transform in OpenCV convention (x right, y down, z forward)."""
        return extrinsics(self.pos, self.rotation)

    def project(self, point: Vec3, width: int, height: int) -> tuple[float, float, float]:
        """Pixel (u, v) of a world point in the upright image, and its depth along the view."""
        p = self.extrinsics() @ np.append(np.asarray(point, dtype=float), 1.0)
        uvw = self.intrinsics(width, height) @ p[:3]
        return float(uvw[0] / uvw[2]), float(uvw[1] / uvw[2]), float(p[2])


def intrinsics(fovy: float, width: int, height: int) -> np.ndarray:
    """The 3x3 pinhole matrix of a MuJoCo camera with vertical field of view ``fovy`` (degrees)."""
    f = 0.5 * height / math.tan(math.radians(fovy) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0], [0.0, 0.0, 1.0]])


def extrinsics(pos: Vec3 | np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """World-to-camera 4x4 (OpenCV axes) of a MuJoCo camera at ``pos`` with camera-to-world
    ``rotation`` (MuJoCo axes: looking along -z, +y up)."""
    r_cam_to_world = np.asarray(rotation, dtype=float) @ np.diag([1.0, -1.0, -1.0])
    t = np.eye(4)
    t[:3, :3] = r_cam_to_world.T
    t[:3, 3] = -r_cam_to_world.T @ np.asarray(pos, dtype=float)
    return t


def model_camera(model, data, name: str, width: int, height: int) -> dict:  # type: ignore[no-untyped-def]
    """A compiled model's camera as plain JSON: intrinsics, and extrinsics when it is fixed.

    A camera on the world body is fixed (its extrinsics are the same in every frame);
    one on another body (the wrist camera) moves with it, so only its mount is given.
    Needs ``data`` after ``mj_forward``.
    """
    import mujoco

    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam < 0:
        raise CameraError(f"the model has no camera {name!r}")
    body = int(model.cam_bodyid[cam])
    out: dict = {
        "camera": name,
        "width": width,
        "height": height,
        "fovy": float(model.cam_fovy[cam]),
        "intrinsics": intrinsics(float(model.cam_fovy[cam]), width, height).tolist(),
        "convention": "OpenCV (x right, y down, z forward); pixel centres at +0.5",
    }
    if body == 0:
        rot = np.asarray(data.cam_xmat[cam]).reshape(3, 3)
        out["extrinsics"] = extrinsics(data.cam_xpos[cam], rot).tolist()
    else:
        out["extrinsics"] = None
        out["mounted_on"] = model.body(body).name
    return out


def look_at(pos: Vec3, target: Vec3, up: Vec3 = (0.0, 0.0, 1.0)) -> Quat:
    """Quaternion (w, x, y, z) of a MuJoCo camera at ``pos`` looking at ``target``."""
    p, t = np.asarray(pos, dtype=float), np.asarray(target, dtype=float)
    forward = t - p
    norm = np.linalg.norm(forward)
    if norm < 1e-9:
        raise CameraError(f"camera at {pos} cannot look at itself")
    forward /= norm
    up_v = np.asarray(up, dtype=float)
    if abs(float(np.dot(forward, up_v / np.linalg.norm(up_v)))) > 0.999:
        up_v = np.array([1.0, 0.0, 0.0])  # looking straight down: image up is world +x
    x = np.cross(forward, up_v)
    x /= np.linalg.norm(x)
    z = -forward
    y = np.cross(z, x)
    return mat_to_quat(np.stack([x, y, z], axis=1))


def mat_to_quat(m: np.ndarray) -> Quat:
    """Rotation matrix to a unit (w, x, y, z) quaternion with w >= 0."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(m, dtype=float).reshape(9))
    if q[0] < 0:
        q = -q
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def quat_to_mat(q: Quat) -> np.ndarray:
    """Unit (w, x, y, z) quaternion to a rotation matrix."""
    import mujoco

    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=float))
    return m.reshape(3, 3)


# LIBERO's kitchen agent-view camera (field facts, section 1).
AGENTVIEW = CameraSpec(
    name="agentview",
    pos=(0.6586, 0.0, 1.6104),
    quat=(0.638, 0.305, 0.305, 0.638),
    fovy=45.0,
)
