"""scene4_wine: pick up the wine bottle at the back and put it on the wine rack.

A top-down Panda cannot close on the bottle's body: the palm sits 3 cm above the
grip site and would hit the cap. So the fingers close on the cap, just below the
bottle's top; the bottle hangs upright from it like a plumb line. The built-in rack's
top region is a level board: the bottle is stood on it. LIBERO's is a board tilted
62.5 degrees from level with a stopper at its foot: the bottle's bottom is brought just
in front of the region, a little above the board, and let go; it leans back onto the
board, its bottom on the region.
"""

from __future__ import annotations

import math

import numpy as np

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion
from occbench.policies.scripted.parts import footing, height, instance_box
from occbench.scene.view import SceneView

CAP_GRIP_DOWN = 0.024  # grip site below the bottle's top: on the cap, palm clear of it
CARRY_CLEARANCE = 0.05  # bottle bottom above the rack's top while carrying
LEAN_GAP = 1.5  # bottle radii (times the board's tilt's sine) the bottom is held off a tilted board


def bottle_target(view: SceneView, rack_region: str, radius: float) -> np.ndarray:
    """Where the bottle's bottom centre goes: on a level region, or in front of a tilted one."""
    centre, rot, half = view.site(rack_region)
    normal = rot[:, 2] if rot[2, 2] >= 0 else -rot[:, 2]
    tilt = math.acos(min(1.0, float(normal[2])))
    return centre + normal * (half[2] + LEAN_GAP * radius * math.sin(tilt))


@plan("scene4_wine")
def bottle_to_rack(m: Motion, view: SceneView) -> Actions:
    """Grip the back bottle's cap, lift it clear of the rack, set it on the region, let go."""
    bottle = "wine_bottle_1"
    cap = height(view, bottle) - CAP_GRIP_DOWN  # grip site above the bottle's bottom
    lo, hi = instance_box(view, bottle)
    radius = float(hi[0] - lo[0]) / 2
    grasp = footing(view, bottle) + [0.0, 0.0, cap]
    yield from m.move(grasp + [0.0, 0.0, 0.08], grip=-1.0, tol=0.008)
    yield from m.move(grasp, speed=0.4, tol=0.003)
    yield from m.close(steps=15)

    stand = bottle_target(view, "wine_rack_1_top_region", radius) + [0.0, 0.0, cap]
    rack_top = instance_box(view, "wine_rack_1")[1][2]
    carry_z = max(rack_top, stand[2] - cap) + cap + CARRY_CLEARANCE
    yield from m.move([*view.eef_pos[:2], carry_z], speed=0.5, tol=0.01)
    yield from m.move([*stand[:2], carry_z], speed=0.4, tol=0.006)
    yield from m.hold(10)  # let the hanging bottle stop swinging

    yield from m.move([*stand[:2], stand[2] + 0.01], speed=0.25, tol=0.004)
    yield from m.move([*stand[:2], stand[2] - 0.003], speed=0.15, tol=0.002, max_steps=20)
    yield from m.open(steps=12)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.08], speed=0.5, tol=0.01)
