"""Scripted plans for the occlusion suite, one per task (see ``plan``)."""

from __future__ import annotations

import numpy as np
from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion, closing_yaw

from occbench.scene.view import SceneView

BOWL_RIM = 0.058  # metres from the bowl's axis to the middle of its wall
BOWL_GRIP_Z = 0.032  # grip-site height above the bowl's bottom when holding its wall


def bowl_grasp(view: SceneView, bowl: str, side: np.ndarray) -> tuple[np.ndarray, float]:
    """Grip point on the bowl's wall on ``side`` of its axis, and the yaw that clamps the wall."""
    centre = view.position(bowl)
    side = np.asarray(side, dtype=float) / np.linalg.norm(side)
    grasp = centre + np.array([side[0], side[1], 0.0]) * BOWL_RIM + [0.0, 0.0, BOWL_GRIP_Z]
    return grasp, closing_yaw(side)


@plan("scene2_bowl")
def bowl_to_left_plate(m: Motion, view: SceneView) -> Actions:
    """Grip the bowl's wall on its -x side, carry it over the left plate, let go."""
    side = np.array([-1.0, 0.0])
    grasp, yaw = bowl_grasp(view, "akita_black_bowl_1", side)
    offset = grasp - view.position("akita_black_bowl_1")
    yield from m.pick(grasp, yaw)
    release = view.position("plate_1") + offset + [0.0, 0.0, 0.03]
    yield from m.place(release, yaw)
