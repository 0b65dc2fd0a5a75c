"""scene4_drawer: put the black bowl at the left in the bottom drawer of the cabinet, close it."""

from __future__ import annotations

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion
from occbench.policies.scripted.parts import drawer
from occbench.policies.scripted.plans.common import bowl_into_drawer, pull_drawer, push_drawer
from occbench.scene.view import SceneView

CABINET = "wooden_cabinet_1"
OPENED = -0.172  # a sideways drawer is pulled this far first: the bowl then clears the handle above
CLOSED = 0.001  # pushed in until the joint reads above this (closed means above 0.0)


@plan("scene4_drawer")
def bowl_in_drawer_closed(m: Motion, view: SceneView) -> Actions:
    """Lower the left bowl into the open bottom drawer, push the drawer shut.

    A drawer that comes out sideways is first drawn out to its end. One that comes out
    towards the robot is left as it starts (open at least 14 cm): the bowl comes down in
    front of the cabinet, and hooking a handle that close to the robot's base drives the
    wrist (joint 6) to its end in LIBERO's world.
    """
    if abs(drawer(view, CABINET, "bottom").out[0]) < 0.5:
        yield from pull_drawer(m, view, CABINET, "bottom", OPENED)
    yield from bowl_into_drawer(m, view, "akita_black_bowl_1", CABINET, "bottom")
    yield from push_drawer(m, view, CABINET, "bottom", CLOSED)
