"""scene2_bowl: put the black bowl on the left plate."""

from __future__ import annotations

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion
from occbench.policies.scripted.plans.common import bowl_grasp
from occbench.scene.view import SceneView


@plan("scene2_bowl")
def bowl_to_left_plate(m: Motion, view: SceneView) -> Actions:
    """Grip the bowl's wall on its -x side, carry it over the left plate, let go."""
    grasp, yaw = bowl_grasp(view, "akita_black_bowl_1", np.array([-1.0, 0.0]))
    offset = grasp - view.position("akita_black_bowl_1")
    yield from m.pick(grasp, yaw)
    release = view.position("plate_1") + offset + [0.0, 0.0, 0.03]
    yield from m.place(release, yaw)
