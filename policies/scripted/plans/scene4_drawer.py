"""scene4_drawer: put the black bowl at the left in the bottom drawer of the cabinet, close it."""

from __future__ import annotations

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion
from occbench.policies.scripted.plans.common import bowl_into_drawer, pull_drawer, push_drawer
from occbench.scene.view import SceneView

CABINET = "wooden_cabinet_1"
OPENED = -0.172  # pulled this far first: the bowl then clears the handle above on its way in
CLOSED = 0.001  # pushed in until the joint reads above this (closed means above 0.0)


@plan("scene4_drawer")
def bowl_in_drawer_closed(m: Motion, view: SceneView) -> Actions:
    """Draw the open bottom drawer out to its end, lower the left bowl in, push the drawer shut."""
    yield from pull_drawer(m, view, CABINET, "bottom", OPENED)
    yield from bowl_into_drawer(m, view, "akita_black_bowl_1", CABINET, "bottom")
    yield from push_drawer(m, view, CABINET, "bottom", CLOSED)
