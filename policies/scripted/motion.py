"""Waypoint motion through robosuite's OSC_POSE controller, for scripted experts.

Every motion is a generator of 7-D actions: it reads the live simulation (a
``SceneView``) each step and yields the delta that moves the grip site towards the
waypoint, with the gripper pointing straight down at a chosen yaw. Plans compose
motions with ``yield from``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import mujoco
import numpy as np

from occbench.scene.view import SceneView

MAX_DPOS = 0.05  # metres per step at action 1 (the controller's output limit)
MAX_DROT = 0.5  # radians per step at action 1
OPEN, CLOSE = -1.0, 1.0
# grip-site orientation pointing straight down at yaw 0: fingers close along world y
DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])

Actions = Iterator[np.ndarray]


def rot_z(yaw: float) -> np.ndarray:
    """Rotation about world z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_angle(r: np.ndarray) -> np.ndarray:
    """The rotation vector of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r).reshape(9))
    v = np.zeros(3)
    mujoco.mju_quat2Vel(v, q, 1.0)
    return v


def closing_yaw(direction: np.ndarray) -> float:
    """The yaw whose fingers close along a horizontal ``direction`` (defined modulo pi)."""
    yaw = math.atan2(direction[1], direction[0]) - math.pi / 2
    return (yaw + math.pi / 2) % math.pi - math.pi / 2  # the smaller turn of the two


class Motion:
    """Motions of the gripper in one env, read from its live simulation."""

    def __init__(self, view: SceneView, gain: float = 1.0) -> None:
        self.view = view
        self.gain = gain
        self.grip = OPEN

    def action(self, target: np.ndarray, yaw: float, grip: float, speed: float = 1.0) -> np.ndarray:
        """One action towards ``target`` with the gripper down at ``yaw``."""
        dpos = (np.asarray(target) - self.view.eef_pos) * self.gain / MAX_DPOS
        norm = np.abs(dpos).max()
        if norm > speed:
            dpos *= speed / norm
        drot = axis_angle((rot_z(yaw) @ DOWN) @ self.view.eef_rot.T) / MAX_DROT
        out = np.zeros(7)
        out[:3] = np.clip(dpos, -1.0, 1.0)
        out[3:6] = np.clip(drot, -1.0, 1.0)
        out[6] = grip
        return out

    def move(
        self,
        target: np.ndarray,
        yaw: float = 0.0,
        *,
        tol: float = 0.006,
        speed: float = 1.0,
        max_steps: int = 120,
        grip: float | None = None,
    ) -> Actions:
        """Go to ``target`` (grip-site position); stop within ``tol`` metres or at max_steps."""
        self.grip = self.grip if grip is None else grip
        target = np.asarray(target, dtype=float)
        for _ in range(max_steps):
            if np.linalg.norm(target - self.view.eef_pos) < tol:
                return
            yield self.action(target, yaw, self.grip, speed)

    def path(self, waypoints: list[np.ndarray], yaw: float = 0.0, **kw: float) -> Actions:
        """Through several waypoints in turn."""
        for w in waypoints:
            yield from self.move(w, yaw, **kw)

    def hold(self, steps: int, yaw: float = 0.0, grip: float | None = None) -> Actions:
        """Stay where the gripper is for ``steps`` steps (to open or close it)."""
        self.grip = self.grip if grip is None else grip
        target = self.view.eef_pos
        for _ in range(steps):
            yield self.action(target, yaw, self.grip)

    def close(self, yaw: float = 0.0, steps: int = 12) -> Actions:
        """Close the fingers where they are."""
        yield from self.hold(steps, yaw, CLOSE)

    def open(self, yaw: float = 0.0, steps: int = 10) -> Actions:
        """Open the fingers where they are."""
        yield from self.hold(steps, yaw, OPEN)

    def pick(
        self,
        grasp: np.ndarray,
        yaw: float,
        *,
        approach: float = 0.12,
        lift: float = 0.15,
    ) -> Actions:
        """Come down on ``grasp`` from ``approach`` above, close, lift by ``lift``."""
        grasp = np.asarray(grasp, dtype=float)
        above = grasp + [0.0, 0.0, approach]
        yield from self.move(above, yaw, grip=OPEN, tol=0.01)
        yield from self.move(grasp, yaw, speed=0.5, tol=0.004)
        yield from self.close(yaw)
        yield from self.move(grasp + [0.0, 0.0, lift], yaw, speed=0.6, tol=0.01)

    def place(
        self, release: np.ndarray, yaw: float, *, approach: float = 0.08, retreat: float = 0.1
    ) -> Actions:
        """Carry to above ``release``, come down, open, go back up."""
        release = np.asarray(release, dtype=float)
        yield from self.move(release + [0.0, 0.0, approach], yaw, tol=0.008)
        yield from self.move(release, yaw, speed=0.4, tol=0.005)
        yield from self.open(yaw)
        yield from self.move(release + [0.0, 0.0, retreat], yaw, speed=0.6, tol=0.01)
