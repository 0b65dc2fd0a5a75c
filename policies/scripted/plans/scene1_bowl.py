"""scene1_bowl: open the bottom drawer of the cabinet and put the bowl in it."""

from __future__ import annotations

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import CLOSE, OPEN, Actions, Motion
from occbench.policies.scripted.plans.common import (
    bowl_grasp,
    hold_pose,
    move_pose,
    tilted_grip,
)
from occbench.scene.view import SceneView

CABINET = "wooden_cabinet_1"
REGION = f"{CABINET}_bottom_region"
BOWL = "akita_black_bowl_1"
TILT = np.radians(56)  # fingers lean into the front: the hand clears the table and the drawer above
OPENED = -0.165  # joint value to pull the drawer to (open below -0.14, travel ends at -0.18)


def pull_drawer(m: Motion, view: SceneView) -> Actions:
    """Clamp the bottom handle bar with tilted fingers, pull it out along the front, let go."""
    front = view.rotation(CABINET)[:, 0]
    rot = tilted_grip(front, TILT)
    finger, across = rot[:, 2], rot[:, 0]
    grasp = view.geom(f"{CABINET}_bottom_drawer_handle")[0] + 0.006 * across
    clear = grasp + 0.12 * front + [0.0, 0.0, 0.08]  # out in front, where the hand can turn
    yield from move_pose(m, clear, rot, grip=OPEN, speed=0.5, tol=0.01, max_steps=150)
    yield from hold_pose(m, rot, 6, CLOSE)  # narrow the fingers so they clear the drawer's face
    m.grip = 0.0  # keep them there
    yield from move_pose(m, grasp - 0.06 * finger, rot, speed=0.4, tol=0.005)
    yield from move_pose(m, grasp, rot, speed=0.2, tol=0.003)
    yield from hold_pose(m, rot, 14, CLOSE)
    goal = grasp + 0.20 * front
    for _ in range(200):
        if view.joint(REGION, "open") < OPENED:
            break
        yield from move_pose(m, goal, rot, speed=0.3, max_steps=1)
    yield from hold_pose(m, rot, 10, OPEN)
    yield from move_pose(m, view.eef_pos - 0.08 * finger, rot, speed=0.5, tol=0.01)


def bowl_into_drawer(m: Motion, view: SceneView) -> Actions:
    """Grip the bowl's -x wall, lower it into the front part of the drawer, let go."""
    front = view.rotation(CABINET)[:, 0]
    grasp, yaw = bowl_grasp(view, BOWL, np.array([-1.0, 0.0]))
    offset = grasp - view.position(BOWL)
    yield from m.pick(grasp, yaw)
    centre, _, half = view.site(REGION)
    inner = centre + front * half[0]  # inside face of the drawer's front panel
    target = inner - front * 0.072  # bowl clear of the front, the hand clear of the handle above
    target[2] = centre[2] - half[2] + 0.01
    yield from m.place(target + offset + [0.0, 0.0, 0.01], yaw, retreat=0.12)


@plan("scene1_bowl")
def open_drawer_bowl_in(m: Motion, view: SceneView) -> Actions:
    """Pull the bottom drawer open, then put the bowl in it."""
    yield from pull_drawer(m, view)
    yield from bowl_into_drawer(m, view)
