"""Grasp geometry shared by several plans."""

from __future__ import annotations

import numpy as np

from occbench.policies.scripted.motion import closing_yaw
from occbench.scene.view import SceneView

BOWL_RIM = 0.058  # metres from the bowl's axis to the middle of its wall
BOWL_GRIP_Z = 0.032  # grip-site height above the bowl's bottom when holding its wall


def bowl_grasp(view: SceneView, bowl: str, side: np.ndarray) -> tuple[np.ndarray, float]:
    """Grip point on the bowl's wall on ``side`` of its axis, and the yaw that clamps the wall."""
    centre = view.position(bowl)
    side = np.asarray(side, dtype=float) / np.linalg.norm(side)
    grasp = centre + np.array([side[0], side[1], 0.0]) * BOWL_RIM + [0.0, 0.0, BOWL_GRIP_Z]
    return grasp, closing_yaw(side)
