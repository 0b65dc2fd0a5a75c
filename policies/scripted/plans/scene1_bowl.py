"""scene1_bowl: open the bottom drawer of the cabinet and put the bowl in it."""

from __future__ import annotations

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import CLOSE, Actions, Motion
from occbench.policies.scripted.plans.common import bowl_grasp, lean_grip, move_pose
from occbench.scene.view import SceneView

CABINET = "wooden_cabinet_1"
REGION = f"{CABINET}_bottom_region"
BOWL = "akita_black_bowl_1"
LEAN = np.radians(50)  # fingers lean into the front: the hand passes under the handle above
FINGER_HALF = 0.0105  # half thickness of a closed Panda finger across its width axis
OVERHANG = 0.006  # how far the fingertips reach past the bar
PRESS = 0.006  # how far the target sits inside the bar: the press that holds the hook
OPENED = -0.165  # joint value to pull the drawer to (open below -0.14, travel ends at -0.18)


def hook_pose(view: SceneView, rot: np.ndarray) -> np.ndarray:
    """Grip-site position with the closed fingers' underside resting on the bar's back-top."""
    bar, _, size = view.geom(f"{CABINET}_bottom_drawer_handle")
    width, finger = rot[:, 1], rot[:, 2]
    return bar + (FINGER_HALF + size[0]) * width - (0.009 - OVERHANG) * finger


def pull_drawer(m: Motion, view: SceneView) -> Actions:
    """Hook the closed fingertips over the bottom handle bar and drag it out along the front."""
    front = view.rotation(CABINET)[:, 0]
    rot = lean_grip(front, LEAN)
    width, finger = rot[:, 1], rot[:, 2]
    start = view.eef_pos + 0.08 * front + [0.0, 0.0, 0.04]
    yield from m.move(start, 0.0, grip=CLOSE, tol=0.02, speed=0.6)
    hook = hook_pose(view, rot)
    above = hook + 0.008 * width
    yield from move_pose(m, above - 0.08 * finger, rot, speed=0.5, tol=0.006, max_steps=150)
    yield from move_pose(m, above, rot, speed=0.25, tol=0.003)
    yield from move_pose(m, hook - PRESS * width, rot, speed=0.2, tol=0.003, max_steps=20)
    for _ in range(250):
        if view.joint(REGION, "open") < OPENED:
            break
        target = hook_pose(view, rot) - PRESS * width + 0.02 * front
        yield from move_pose(m, target, rot, speed=0.3, max_steps=1)
    yield from move_pose(m, view.eef_pos + 0.02 * width, rot, speed=0.3, tol=0.005, max_steps=20)
    yield from move_pose(m, view.eef_pos - 0.06 * finger, rot, speed=0.5, tol=0.01)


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
