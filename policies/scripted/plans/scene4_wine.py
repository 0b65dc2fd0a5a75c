"""scene4_wine: pick up the wine bottle at the back and put it on the wine rack.

A top-down Panda cannot close on the bottle's body: the palm sits 3 cm above the
grip site and would hit the cap 30 cm up. So the fingers close on the foil cap,
just below its top; the bottle hangs upright from it like a plumb line, which is
also how it is set down on the rack's top board.
"""

from __future__ import annotations

from occbench.policies.scripted import plan
from occbench.policies.scripted.motion import Actions, Motion
from occbench.scene.view import SceneView

CAP_GRIP_Z = 0.276  # grip-site height above the bottle's bottom: on the cap, palm clear of it
CARRY_CLEARANCE = 0.05  # bottle bottom above the rack board while carrying


@plan("scene4_wine")
def bottle_to_rack(m: Motion, view: SceneView) -> Actions:
    """Grip the back bottle's cap, lift it clear of the rack, stand it on the board, let go."""
    bottle = "wine_bottle_1"
    grasp = view.position(bottle) + [0.0, 0.0, CAP_GRIP_Z]
    yield from m.move(grasp + [0.0, 0.0, 0.08], grip=-1.0, tol=0.008)
    yield from m.move(grasp, speed=0.4, tol=0.003)
    yield from m.close(steps=15)

    centre, _, half = view.site("wine_rack_1_top_region")
    board = centre[2] + half[2]
    carry_z = board + CAP_GRIP_Z + CARRY_CLEARANCE
    yield from m.move([*view.eef_pos[:2], carry_z], speed=0.5, tol=0.01)
    yield from m.move([*centre[:2], carry_z], speed=0.4, tol=0.006)
    yield from m.hold(10)  # let the hanging bottle stop swinging

    stand = [*centre[:2], board + CAP_GRIP_Z]  # grip site with the bottle's bottom on the board
    yield from m.move([*stand[:2], stand[2] + 0.01], speed=0.25, tol=0.004)
    yield from m.move([*stand[:2], stand[2] - 0.003], speed=0.15, tol=0.002, max_steps=20)
    yield from m.open(steps=12)
    yield from m.move(view.eef_pos + [0.0, 0.0, 0.08], speed=0.5, tol=0.01)
