"""scene1_bowl: open the bottom drawer of the cabinet and put the bowl in it."""

from __future__ import annotations

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion
from occbench.policies.scripted.plans.common import bowl_into_drawer, pull_drawer
from occbench.scene.view import SceneView

CABINET = "wooden_cabinet_1"
OPENED = -0.172  # joint value to pull the drawer to (open below -0.14, travel ends at -0.18)


@plan("scene1_bowl")
def open_drawer_bowl_in(m: Motion, view: SceneView) -> Actions:
    """Hook the bottom drawer's handle and drag it open, then lower the bowl into it."""
    yield from pull_drawer(m, view, CABINET, "bottom", OPENED)
    yield from bowl_into_drawer(m, view, "akita_black_bowl_1", CABINET, "bottom")
