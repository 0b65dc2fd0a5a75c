"""scene1_bowl: open the bottom drawer of the cabinet and put the bowl in it.

The Panda hand is 0.2 m wide and the handle bar sits 35 mm proud of the front,
68 mm above the table and 105 mm below the next handle: no grasp of the bar
fits. Instead the closed fingers, leaning into the front, hook over the bar and
drag it out. The bowl is carried with the fingers leaning the same way, which
keeps the forearm off the cabinet's top corner.
"""

from __future__ import annotations

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import CLOSE, OPEN, Actions, Motion
from occbench.policies.scripted.plans.common import (
    bowl_wall,
    grip_rot,
    hold_pose,
    leaning,
    move_pose,
)
from occbench.scene.view import SceneView

CABINET = "wooden_cabinet_1"
REGION = f"{CABINET}_bottom_region"
BOWL = "akita_black_bowl_1"
HOOK_LEAN = np.radians(50)  # fingers lean into the front: the hand passes under the handle above
FINGER_HALF = 0.0105  # half thickness of a closed Panda finger across its width
OVERHANG = 0.006  # how far the fingertips reach past the bar
PRESS = 0.006  # how far the target sits inside the bar: the press that keeps the hook on
OPENED = -0.165  # joint value to pull the drawer to (open below -0.14, travel ends at -0.18)
BOWL_LEAN = np.radians(20)  # lean of the bowl grip, for the forearm's sake
GRIP_HEIGHT = 0.038  # grip height on the bowl's wall above its bottom
BOWL_INSET = (0.075, 0.04)  # bowl centre: behind the drawer front's inside face, and to +x
DROP = 0.012  # release height of the bowl's bottom above the drawer floor


def hook_pose(view: SceneView, rot: np.ndarray) -> np.ndarray:
    """Grip-site position with the closed fingers' underside resting on the bar's back-top."""
    bar, _, size = view.geom(f"{CABINET}_bottom_drawer_handle")
    width, finger = rot[:, 1], rot[:, 2]
    return bar + (FINGER_HALF + size[0]) * width - (0.009 - OVERHANG) * finger


def hook_rot(view: SceneView) -> np.ndarray:
    """Fingers closing along the bar, leaning into the front, their width axis pointing up-back."""
    along, front = view.rotation(CABINET)[:, 1], view.rotation(CABINET)[:, 0]
    rot = grip_rot(along, leaning(front, HOOK_LEAN))
    return rot if rot[2, 1] > 0 else grip_rot(-along, leaning(front, HOOK_LEAN))


def pull_drawer(m: Motion, view: SceneView) -> Actions:
    """Hook the closed fingertips over the bottom handle bar and drag it out along the front."""
    front = view.rotation(CABINET)[:, 0]
    rot = hook_rot(view)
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
    """Grip the bowl's -x wall with leaning fingers, lower it into the drawer's front part."""
    front = view.rotation(CABINET)[:, 0]
    side = np.array([-1.0, 0.0])
    grasp, normal = bowl_wall(view, BOWL, side, GRIP_HEIGHT)
    rot = grip_rot(normal, leaning(front, BOWL_LEAN))
    hold = grasp - view.position(BOWL)
    yield from move_pose(m, grasp + [0.0, 0.0, 0.10], rot, grip=OPEN, speed=0.8, tol=0.01, max_steps=150)
    yield from move_pose(m, grasp, rot, speed=0.4, tol=0.004)
    yield from hold_pose(m, rot, 14, CLOSE)
    centre, _, half = view.site(REGION)
    spot = centre + front * (half[0] - BOWL_INSET[0]) + [BOWL_INSET[1], 0.0, 0.0]
    spot[2] = centre[2] - half[2] + DROP
    release = spot + hold
    carry = release[2] + 0.13
    yield from move_pose(m, view.eef_pos + [0.0, 0.0, carry - view.eef_pos[2]], rot, speed=0.6, tol=0.01)
    yield from move_pose(m, release + [0.0, 0.0, carry - release[2]], rot, speed=0.8, tol=0.01, max_steps=150)
    yield from move_pose(m, release, rot, speed=0.4, tol=0.004)
    yield from hold_pose(m, rot, 10, OPEN)
    yield from move_pose(m, release - 0.08 * rot[:, 2], rot, speed=0.5, tol=0.01)


@plan("scene1_bowl")
def open_drawer_bowl_in(m: Motion, view: SceneView) -> Actions:
    """Pull the bottom drawer open, then put the bowl in it."""
    yield from pull_drawer(m, view)
    yield from bowl_into_drawer(m, view)
