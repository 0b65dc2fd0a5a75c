"""scene8_moka: turn off the stove and put the moka pot on top of the cabinet.

The pot goes first (it stands at the robot's end of the table; the knob, hidden
from the agent view by the microwave, stays out of the wrist's view until the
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
from occbench.policies.scripted.parts import footing, height, knob
from occbench.scene.view import SceneView

POT = "moka_pot_1"
STOVE = "flat_stove_1"
POT_GRIP_DOWN = 0.025  # grip site below the pot's top: pads on the jug rim, palm over the lid
CLEAR = 0.05  # pot bottom above the cabinet's top while carrying
LEVER_DEPTH = 0.015  # grip site at most this far below the knob's top: pads on the lever
LEVER_FLOOR = 0.0275  # and at least this far above its base: fingertips clear of the dial
OFF = -0.12  # knob angle to turn to (off is below 0; the built-in knob stops at -0.5)
LEAD = 0.3  # rad the gripper's yaw runs ahead of the lever while turning
YAW_MAX, YAW_MIN = 1.6, -2.2  # the gripper yaws a knob grip starts below and turns down to


def pot_to_cabinet(m: Motion, view: SceneView) -> Actions:
    """Pick the pot by its jug rim and stand it on the middle of the cabinet's top."""
    yaw = closing_yaw(view.rotation(POT)[:, 0])  # handle and spout lie along the pot's y
    grip_z = height(view, POT) - POT_GRIP_DOWN
    grasp = footing(view, POT) + [0.0, 0.0, grip_z]
    yield from m.move([*view.eef_pos[:2], grasp[2] + 0.08], yaw, grip=-1.0, tol=0.01)
    yield from m.move(grasp + [0.0, 0.0, 0.08], yaw, tol=0.006)
    grasp = footing(view, POT) + [0.0, 0.0, grip_z]
    yield from m.move(grasp, yaw, speed=0.4, tol=0.003, max_steps=50)
    yield from m.close(yaw, steps=15)

    centre, _, half = view.site("wooden_cabinet_1_top_side")
    top = centre[2] + half[2]
    high = top + CLEAR + grip_z
    yield from m.move([*view.eef_pos[:2], high], yaw, speed=0.6, tol=0.01)
    held = view.eef_pos - footing(view, POT)
    yield from m.move([*centre[:2], high], yaw, speed=0.6, tol=0.006)
    yield from m.hold(5, yaw)
    release = np.array([*centre[:2], top]) + held
    # (LIBERO's cabinet top is at the edge of the arm's reach: do not wait for the last mm)
    yield from m.move(release + [0.0, 0.0, 0.02], yaw, speed=0.4, tol=0.005, max_steps=50)
    yield from m.move(release + [0.0, 0.0, 0.003], yaw, speed=0.2, tol=0.003, max_steps=30)
    yield from m.open(yaw, steps=12)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.08], yaw, speed=0.6, tol=0.01)


def knob_off(m: Motion, view: SceneView) -> Actions:
    """Close the fingers on the knob's lever and turn it about the knob's axis to off.

    The lever is symmetric, so a grip at yaw and at yaw + pi are the same; each grip takes
    the turn of that family that leaves the wrist the most room (at most ``YAW_MAX``), and
    when the wrist reaches ``YAW_MIN`` before the knob reads off, the fingers let go, go
    up and take the lever again (LIBERO's knob starts up to 2.1 rad on).
    """
    k = knob(view, STOVE)
    depth = min(LEVER_DEPTH, max(0.0, k.top - k.base - LEVER_FLOOR))
    axis = np.array([k.axis[0], k.axis[1], k.top - depth])
    # close across the lever: the yaw that closes along the lever's normal, as the knob turns
    start = math.atan2(-k.lever[0], k.lever[1]) - k.q  # the lever's heading at q = 0

    def yaw(q: float) -> float:
        y = start + q - math.pi / 2
        return y - math.pi * math.ceil((y - YAW_MAX) / math.pi)

    off = max(OFF, k.lowest / 2)  # LIBERO's knob stops at -0.005, just past off (below 0)
    q = k.q
    yield from m.move([*axis[:2], view.eef_pos[2]], yaw(q), grip=-1.0, tol=0.01)  # over, down
    for _grip in range(3):
        turn = yaw(q)
        yield from m.move(axis + [0.0, 0.0, 0.06], turn, grip=-1.0, tol=0.005)
        yield from m.move(axis, turn, speed=0.3, tol=0.003)
        yield from m.close(turn, steps=12)
        q0 = q
        for _ in range(150):
            q = view.joint(STOVE, "turn")
            if q < off or turn + (q - q0) - LEAD < YAW_MIN:
                break
            yield m.action(axis, turn + (q - q0) - LEAD, m.grip, speed=0.3)
        # let go where the hand is: turning back first would drag LIBERO's knob (stopped at
        # -0.005) back above off
        held = turn + (q - q0) - LEAD
        yield from m.open(held, steps=10)
        yield from m.move(view.eef_pos + [0.0, 0.0, 0.06], held, speed=0.6, tol=0.01)
        q = view.joint(STOVE, "turn")
        if q < off:
            break
        for y in np.linspace(held, yaw(q), 5)[1:]:  # turn back by steps: never the long way
            yield from m.hold(8, y)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.04], yaw(q), speed=0.6, tol=0.01)


@plan("scene8_moka")
def moka_and_stove(m: Motion, view: SceneView) -> Actions:
    """The pot onto the cabinet first, then the knob to off."""
    yield from pot_to_cabinet(m, view)
    yield from knob_off(m, view)
