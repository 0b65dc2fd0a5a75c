"""Grasp geometry shared by several plans."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from occbench.policies.scripted.motion import MAX_DROT, Actions, Motion, axis_angle, closing_yaw
from occbench.scene.view import SceneView

BOWL_RIM = 0.058  # metres from the bowl's axis to the middle of its wall
BOWL_GRIP_Z = 0.032  # grip-site height above the bowl's bottom when holding its wall


def bowl_grasp(view: SceneView, bowl: str, side: np.ndarray) -> tuple[np.ndarray, float]:
    """Grip point on the bowl's wall on ``side`` of its axis, and the yaw that clamps the wall."""
    centre = view.position(bowl)
    side = np.asarray(side, dtype=float) / np.linalg.norm(side)
    grasp = centre + np.array([side[0], side[1], 0.0]) * BOWL_RIM + [0.0, 0.0, BOWL_GRIP_Z]
    return grasp, closing_yaw(side)


def grip_rot(close: np.ndarray, finger: np.ndarray) -> np.ndarray:
    """Grip-site rotation that closes the fingers along ``close`` and points them along ``finger``.

    ``finger`` is made perpendicular to ``close``; the columns are the closing axis,
    the finger-width axis and the finger axis (the grip site's z).
    """
    x = np.asarray(close, dtype=float) / np.linalg.norm(close)
    z = np.asarray(finger, dtype=float) - np.dot(finger, x) * x
    z /= np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def leaning(front: np.ndarray, lean: float) -> np.ndarray:
    """A finger direction tilted ``lean`` rad from straight down towards -``front``."""
    back = -np.array([front[0], front[1], 0.0]) / np.hypot(front[0], front[1])
    return math.sin(lean) * back - math.cos(lean) * np.array([0.0, 0.0, 1.0])


BOWL_WALL = ((0.036, 0.004), (0.058, 0.0489))  # (radius, height) of the wall's foot and rim


def bowl_wall(view: SceneView, bowl: str, side: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A point on the middle of the bowl's wall at ``height`` on ``side``, and the wall's outward normal."""
    (r0, z0), (r1, z1) = BOWL_WALL
    side = np.array([side[0], side[1], 0.0]) / np.hypot(side[0], side[1])
    radius = r0 + (r1 - r0) * (height - z0) / (z1 - z0)
    flare = math.atan2(r1 - r0, z1 - z0)
    point = view.position(bowl) + radius * side + [0.0, 0.0, height]
    return point, math.cos(flare) * side - math.sin(flare) * np.array([0.0, 0.0, 1.0])


def pose_action(
    m: Motion, target: np.ndarray, rot: np.ndarray, grip: float, speed: float = 1.0
) -> np.ndarray:
    """Like ``Motion.action`` but towards any grip-site rotation ``rot``, turning at ``speed``."""
    act = m.action(target, 0.0, grip, speed)
    turn = axis_angle(rot @ m.view.eef_rot.T) / MAX_DROT
    act[3:6] = turn * min(1.0, speed / max(np.abs(turn).max(), 1e-9))
    return act


def move_pose(
    m: Motion,
    target: np.ndarray,
    rot: np.ndarray,
    *,
    grip: float | None = None,
    tol: float = 0.006,
    rot_tol: float = 0.05,
    speed: float = 1.0,
    max_steps: int = 120,
) -> Actions:
    """Go to ``target`` with the grip site at rotation ``rot``, within ``tol`` m and ``rot_tol`` rad."""
    m.grip = m.grip if grip is None else grip
    target = np.asarray(target, dtype=float)
    for _ in range(max_steps):
        turn = np.linalg.norm(axis_angle(rot @ m.view.eef_rot.T))
        if np.linalg.norm(target - m.view.eef_pos) < tol and turn < rot_tol:
            return
        yield pose_action(m, target, rot, m.grip, speed)


def hold_pose(m: Motion, rot: np.ndarray, steps: int, grip: float | None = None) -> Actions:
    """Stay put at rotation ``rot`` for ``steps`` steps with gripper command ``grip``."""
    m.grip = m.grip if grip is None else grip
    target = m.view.eef_pos
    for _ in range(steps):
        yield pose_action(m, target, rot, m.grip)


def body_box(view: SceneView, body: str) -> tuple[np.ndarray, np.ndarray]:
    """World-axis bounding box (lo, hi corners) of the geoms of one body, by full name."""
    model, data = view.model, view.data
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if b < 0:
        raise KeyError(f"no body named {body!r}")
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    corners = [
        data.geom_xpos[g]
        + (model.geom_aabb[g, :3] + signs * model.geom_aabb[g, 3:])
        @ data.geom_xmat[g].reshape(3, 3).T
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == b
    ]
    pts = np.vstack(corners)
    return pts.min(axis=0), pts.max(axis=0)
