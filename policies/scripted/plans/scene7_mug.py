"""scene7_mug: put the yellow and white mug on the plate.

The fingers straddle the whole mug near its rim, closing across it at right angles
to the handle, so the mug is centred in the grip; it is carried high over the open
microwave door and set down on the plate's centre.
"""

from __future__ import annotations

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion, closing_yaw
from occbench.scene.view import SceneView

MUG_GRIP_Z = 0.068  # grip-site height above the mug's bottom: pads on the band, palm above the rim
OVER_DOOR = 0.06  # mug bottom above the door's top edge while carrying


@plan("scene7_mug")
def mug_to_plate(m: Motion, view: SceneView) -> Actions:
    """Close across the mug's body, lift it over the door, lower it onto the plate, let go."""
    mug = "white_yellow_mug_1"
    handle = view.rotation(mug)[:, 1]  # the handle sticks out along the mug's local +y
    yaw = closing_yaw(np.cross([0.0, 0.0, 1.0], handle))
    door_pos, door_rot, door_size = view.geom("microwave_1_door_frame")
    door_top = door_pos[2] + np.abs(door_rot[2]) @ door_size
    high = door_top + OVER_DOOR + MUG_GRIP_Z  # grip-site height that carries the mug over the door

    # the door stands between the gripper's start and the mug: go over it
    yield from m.move([*view.eef_pos[:2], high], yaw, grip=-1.0, tol=0.01)
    yield from m.move([*view.position(mug)[:2], high], yaw, tol=0.006)
    grasp = view.position(mug) + [0.0, 0.0, MUG_GRIP_Z]
    yield from m.move(grasp + [0.0, 0.0, 0.04], yaw, speed=0.6, tol=0.004)
    yield from m.move(grasp, yaw, speed=0.3, tol=0.003)
    yield from m.close(yaw, steps=15)

    yield from m.move([*view.eef_pos[:2], high], yaw, speed=0.6, tol=0.01)
    plate = view.position("plate_1")
    yield from m.move([*plate[:2], high], yaw, speed=0.6, tol=0.008)
    yield from m.move(plate + [0.0, 0.0, MUG_GRIP_Z + 0.04], yaw, speed=0.5, tol=0.006)
    yield from m.move(plate + [0.0, 0.0, MUG_GRIP_Z + 0.008], yaw, speed=0.25, tol=0.003)
    yield from m.open(yaw, steps=12)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.1], yaw, speed=0.5, tol=0.01)
