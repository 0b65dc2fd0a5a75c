"""scene7_mug: put the yellow and white mug on the plate.

The fingers clamp the mug's wall at its rim, away from the handle and towards the
robot, one finger inside the mug. The open microwave door stands between the gripper and the
mug (and the plate), so every crossing of the door is made high above its top edge;
elsewhere the gripper stays low, where the far-reaching arm is not stretched.
"""

from __future__ import annotations

import math

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion, closing_yaw
from occbench.policies.scripted.parts import (
    body_geoms,
    door_box,
    footing,
    geom_corners,
    height,
)
from occbench.scene.view import SceneView

MUG = "white_yellow_mug_1"
WALL_HALF = 0.0035  # half the mug wall's thickness: the rim's middle is this far inside
GRIP_DOWN = 0.012  # grip site below the mug's top: pads on the rim, palm above it
CLEAR = 0.06  # mug bottom above the door's top edge when crossing it


def handle_dir(view: SceneView) -> np.ndarray:
    """Horizontal unit vector from the mug's axis to its handle.

    The handle is the mug's collision geom whose centre lies furthest from its axis (the
    built-in mug's handle sticks out along its local +y, LIBERO's along another axis).
    """
    inst = view.index.instance(MUG)
    axis = view.position(MUG)
    geoms = body_geoms(view, inst.bodies, collision=True)
    off = [view.data.geom_xpos[g][:2] - axis[:2] for g in geoms]
    far = max(off, key=lambda v: float(np.hypot(*v)))
    return np.array([*far, 0.0]) / np.hypot(*far)


def rim_radius(view: SceneView, handle: np.ndarray) -> float:
    """Metres from the mug's axis to the middle of its wall, across the handle's direction."""
    across = np.array([-handle[1], handle[0], 0.0])
    inst = view.index.instance(MUG)
    corners = np.vstack([geom_corners(view, g) for g in body_geoms(view, inst.bodies, True)])
    reach = (corners - view.position(MUG)) @ across
    return float(reach.max() - reach.min()) / 2 - WALL_HALF


def grip_side(view: SceneView) -> np.ndarray:
    """Unit vector from the mug's axis to the rim point to clamp.

    Away from the handle, turned 45 degrees towards the robot (-x): the mug stands at
    the far edge of the arm's reach, and the hand, which lies along this vector,
    stays clear of the door's free edge.
    """
    handle = handle_dir(view)
    away = math.atan2(handle[1], handle[0]) + math.pi
    angle = min((away - math.pi / 4, away + math.pi / 4), key=math.cos)
    return np.array([math.cos(angle), math.sin(angle), 0.0])


@plan("scene7_mug")
def mug_to_plate(m: Motion, view: SceneView) -> Actions:
    """Clamp the rim, lift the mug over the door, lower it onto the plate's centre, let go."""
    side = grip_side(view)
    yaw = closing_yaw(side)
    grip_z = height(view, MUG) - GRIP_DOWN
    offset = side * rim_radius(view, handle_dir(view)) + [0.0, 0.0, grip_z]  # from the footing
    _, door_hi = door_box(view, "microwave_1")
    high = door_hi[2] + CLEAR + grip_z
    past = door_hi[0] + 0.07  # x in front of the door: low enough there

    grasp = footing(view, MUG) + offset
    yield from m.move([*view.eef_pos[:2], high], yaw, grip=-1.0, tol=0.01)
    yield from m.move([past, grasp[1], high], yaw, tol=0.01)
    yield from m.move(grasp + [0.0, 0.0, 0.06], yaw, tol=0.006)
    grasp = footing(view, MUG) + offset
    yield from m.move(grasp, yaw, speed=0.4, tol=0.004, max_steps=60)
    yield from m.close(yaw, steps=15)

    yield from m.move(grasp + [0.0, 0.0, 0.06], yaw, speed=0.5, tol=0.01)
    held = view.eef_pos - footing(view, MUG)  # where the mug really sits in the grip
    yield from m.move([past, grasp[1], high], yaw, speed=0.6, tol=0.01)
    release = footing(view, "plate_1") + held
    yield from m.move([*release[:2], high], yaw, speed=0.6, tol=0.008)
    yield from m.move(release + [0.0, 0.0, 0.04], yaw, speed=0.5, tol=0.005)
    yield from m.move(release + [0.0, 0.0, 0.004], yaw, speed=0.25, tol=0.003, max_steps=30)
    yield from m.open(yaw, steps=12)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.1], yaw, speed=0.5, tol=0.01)
