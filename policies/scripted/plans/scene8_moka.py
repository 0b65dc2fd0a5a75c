"""scene8_moka: turn off the stove and put the moka pot on top of the cabinet.

The pot goes first (it stands between the stove and the cabinet; the knob, hidden
from the agent view by a storage box, stays out of the wrist's view until the
gripper comes over the stove): the fingers close across its jug rim (at right
angles to the handle and spout, palm above the lid), lift it well above the
cabinet and set it on the cabinet's top. Then the open fingers come down astride
the knob's lever, close on it, and the gripper turns about the knob's axis,
leading the lever round until the knob reads off.
"""

from __future__ import annotations

import math

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion, closing_yaw
from occbench.scene.view import SceneView

POT = "moka_pot_1"
STOVE = "flat_stove_1"
POT_GRIP_Z = 0.118  # grip site above the pot's bottom: pads on the jug rim, palm over the lid
CLEAR = 0.05  # pot bottom above the cabinet's top while carrying
LEVER_GRIP = 0.0115  # grip site above the knob's top: fingertips clear of it, pads on the lever
OFF = -0.12  # knob angle to turn to (off is below 0, the joint stops at -0.5)
LEAD = 0.3  # rad the gripper's yaw runs ahead of the lever while turning


def pot_to_cabinet(m: Motion, view: SceneView) -> Actions:
    """Pick the pot by its jug rim and stand it on the middle of the cabinet's top."""
    yaw = closing_yaw(view.rotation(POT)[:, 0])  # handle and spout lie along the pot's y
    grasp = view.position(POT) + [0.0, 0.0, POT_GRIP_Z]
    yield from m.move([*view.eef_pos[:2], grasp[2] + 0.08], yaw, grip=-1.0, tol=0.01)
    yield from m.move(grasp + [0.0, 0.0, 0.08], yaw, tol=0.006)
    grasp = view.position(POT) + [0.0, 0.0, POT_GRIP_Z]
    yield from m.move(grasp, yaw, speed=0.4, tol=0.003)
    yield from m.close(yaw, steps=15)

    centre, _, half = view.site("wooden_cabinet_1_top_side")
    top = centre[2] + half[2]
    high = top + CLEAR + POT_GRIP_Z
    yield from m.move([*view.eef_pos[:2], high], yaw, speed=0.6, tol=0.01)
    held = view.eef_pos - view.position(POT)
    yield from m.move([*centre[:2], high], yaw, speed=0.6, tol=0.006)
    yield from m.hold(5, yaw)
    release = np.array([*centre[:2], top]) + held
    yield from m.move(release + [0.0, 0.0, 0.02], yaw, speed=0.4, tol=0.005)
    yield from m.move(release + [0.0, 0.0, 0.003], yaw, speed=0.2, tol=0.003, max_steps=30)
    yield from m.open(yaw, steps=12)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.08], yaw, speed=0.6, tol=0.01)


def knob_off(m: Motion, view: SceneView) -> Actions:
    """Close the fingers on the knob's lever and turn it about the knob's axis to off."""
    knob, _, size = view.geom(f"{STOVE}_knob")
    axis = np.array([knob[0], knob[1], knob[2] + size[1] + LEVER_GRIP])  # knob top + clearance
    q = view.joint(STOVE, "turn")
    # the lever lies along (-sin q, cos q): close across it, along (cos q, sin q)
    yaw = q - math.pi / 2
    yield from m.move([*axis[:2], view.eef_pos[2]], yaw, grip=-1.0, tol=0.01)  # over, then down
    yield from m.move(axis + [0.0, 0.0, 0.06], yaw, tol=0.005)
    yield from m.move(axis, yaw, speed=0.3, tol=0.003)
    yield from m.close(yaw, steps=12)
    for _ in range(150):
        q = view.joint(STOVE, "turn")
        if q < OFF:
            break
        yield m.action(axis, q - math.pi / 2 - LEAD, m.grip, speed=0.3)
    yield from m.hold(5, q - math.pi / 2)
    yield from m.open(q - math.pi / 2, steps=10)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.1], q - math.pi / 2, speed=0.6, tol=0.01)


@plan("scene8_moka")
def moka_and_stove(m: Motion, view: SceneView) -> Actions:
    """The pot onto the cabinet first, then the knob to off."""
    yield from pot_to_cabinet(m, view)
    yield from knob_off(m, view)
