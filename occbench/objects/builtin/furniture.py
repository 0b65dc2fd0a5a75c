"""Wooden furniture fixtures: the three-drawer cabinet and the wine rack.

The cabinet is made to the size of LIBERO's ``wooden_cabinet`` (25 cm wide, 19 cm deep
plus its drawer fronts, 22.5 cm tall; three drawers 70 mm apart whose handles stand 26 mm
proud, 16 cm of travel), so that one task file hides its cue alike in both looks: at 34 cm
it hid the stove's knob from ring_240 in scene8_moka, where LIBERO's does not.

The cabinet is modelled with its front at +x, then turned inside its object by
``FRONT_AS_LIBERO`` so that, as LIBERO's, it faces local -y at yaw 0. A drawer's
slide joint moves it out through the front for a negative value; its ``ref`` is
0.0025, inside LIBERO's closed range, so a freshly reset cabinet reads closed.
"""

from __future__ import annotations

from occbench.objects.base import Articulation, ObjectInfo
from occbench.objects.builtin.mjcf import FRONT_AS_LIBERO, Category, Mjcf, faced_footprint, fmt

WOOD = (0.50, 0.31, 0.15, 1)
WOOD_FRONT = (0.66, 0.44, 0.23, 1)
WOOD_LIGHT = (0.74, 0.55, 0.32, 1)
HANDLE_METAL = (0.12, 0.12, 0.13, 1)

CAB_DEPTH = 0.19
CAB_WIDTH = 0.25
CAB_HEIGHT = 0.225
CAB_SIDE = 0.01
CAB_BACK = 0.008
CAB_PLINTH = 0.01
CAB_TOP = 0.01
CAB_DIVIDER = 0.005
DRAWERS = ("bottom", "middle", "top")
COMPARTMENT = (CAB_HEIGHT - CAB_PLINTH - CAB_TOP - 2 * CAB_DIVIDER) / 3
GAP = 0.003
FRONT_PROUD = 0.012
"""How far the drawer fronts stand out of the carcass."""
HANDLE_X = CAB_DEPTH / 2 + FRONT_PROUD + 0.026
"""x of the handle bar's axis: 26 mm proud of the drawer fronts, as LIBERO's."""
DRAWER_TRAVEL = (-0.16, 0.01)
DRAWER_REF = 0.0025


def _drawer(m: Mjcf, level: str, z0: float) -> None:
    """One drawer body: front panel, hollow tray, handle bar and its region site."""
    hx, hy = CAB_DEPTH / 2, CAB_WIDTH / 2 - CAB_SIDE - GAP
    back = -hx + CAB_BACK + 0.012
    body = m.body(m.obj, f"{level}_drawer", (0, 0, z0))
    m.joint(
        body,
        f"{level}_drawer_joint",
        "slide",
        (-1, 0, 0),
        range=fmt(DRAWER_TRAVEL),
        ref=f"{DRAWER_REF}",
        damping="8",
        frictionloss="0.3",
        armature="0.02",
    )
    front = hx
    m.box(  # proud of the carcass and as wide as it, as LIBERO's fronts: it stops the drawer
        body,
        f"{level}_drawer_front",
        (front + 0.0005, -CAB_WIDTH / 2, GAP),
        (hx + FRONT_PROUD, CAB_WIDTH / 2, COMPARTMENT - GAP),
        WOOD_FRONT,
        0.12,
    )
    m.box(body, f"{level}_drawer_floor", (back, -hy, 0.004), (front, hy, 0.010), WOOD, 0.08)
    wall, top = 0.006, COMPARTMENT - 0.008
    for side, sign in (("left", -1), ("right", 1)):
        y_in, y_out = sign * (hy - wall), sign * hy
        m.box(
            body,
            f"{level}_drawer_{side}",
            (back, min(y_in, y_out), 0.010),
            (front, max(y_in, y_out), top),
            WOOD,
            0.04,
        )
    m.box(
        body,
        f"{level}_drawer_back",
        (back, -hy + wall, 0.010),
        (back + wall, hy - wall, top),
        WOOD,
        0.03,
    )
    zh = COMPARTMENT / 2
    for side, sign in (("left", -1), ("right", 1)):
        m.box(
            body,
            f"{level}_drawer_post_{side}",
            (hx + FRONT_PROUD, sign * 0.035 - 0.005, zh - 0.006),
            (HANDLE_X, sign * 0.035 + 0.005, zh + 0.006),
            HANDLE_METAL,
            0.01,
        )
    m.geom(
        body,
        f"{level}_drawer_handle",
        "capsule",
        (0.007,),
        HANDLE_METAL,
        0.02,
        fromto=fmt((HANDLE_X, -0.045, zh, HANDLE_X, 0.045, zh)),
    )
    m.region(
        # the tray's inside, up to the top of its walls: a bowl held above them is not "in"
        body,
        f"{level}_region",
        (back + wall, -hy + wall, 0.005),
        (front, hy - wall, top),
    )


def wooden_cabinet() -> str:
    """The brown cabinet: plinth, sides, back, top, two dividers and three drawers."""
    m = Mjcf("wooden_cabinet", facing=FRONT_AS_LIBERO)
    hx, hy, h = CAB_DEPTH / 2, CAB_WIDTH / 2, CAB_HEIGHT
    y_in = hy - CAB_SIDE
    m.box(m.obj, "plinth", (-hx, -hy, 0), (hx, hy, CAB_PLINTH), WOOD, 1.0)
    m.box(m.obj, "top", (-hx, -hy, h - CAB_TOP), (hx, hy, h), WOOD, 0.8)
    m.box(m.obj, "side_left", (-hx, -hy, CAB_PLINTH), (hx, -y_in, h - CAB_TOP), WOOD, 0.7)
    m.box(m.obj, "side_right", (-hx, y_in, CAB_PLINTH), (hx, hy, h - CAB_TOP), WOOD, 0.7)
    m.box(m.obj, "back", (-hx, -y_in, CAB_PLINTH), (-hx + CAB_BACK, y_in, h - CAB_TOP), WOOD, 0.6)
    z = CAB_PLINTH
    for i, level in enumerate(DRAWERS):
        _drawer(m, level, z)
        z += COMPARTMENT
        if i < len(DRAWERS) - 1:
            m.box(
                m.obj,
                f"divider_{i}",
                (-hx + CAB_BACK, -y_in, z),
                (hx, y_in, z + CAB_DIVIDER),
                WOOD,
                0.3,
            )
            z += CAB_DIVIDER
    m.region(m.obj, "top_side", (-hx + 0.01, -hy + 0.01, h - 0.02), (hx - 0.01, hy - 0.01, h))
    return m.xml(CAB_HEIGHT, 0.18)


def _drawer_articulation(level: str) -> Articulation:
    return Articulation(
        joint=f"{level}_drawer_joint",
        kind="open",
        on_range=(-0.16, -0.14),
        off_range=(0.0, 0.005),
        on_below=True,
        on_threshold=-0.14,
        off_threshold=0.0,
        sites=(f"{level}_region",),
    )


RACK_DEPTH = 0.25
RACK_WIDTH = 0.25
RACK_RAIL_TOP = 0.15
RACK_HEIGHT = 0.165
RACK_WELL_HALF = 0.046
"""Half the inside width of the square collar a bottle stands in: a bottle's radius
(3.4 cm) and 1.2 cm of play. A bottle set down more than that off the collar's
centre lands on its wall, not inside it."""
RACK_WELL_WALL = 0.01
RACK_WELL_HEIGHT = 0.015
RACK_WELL_REGION = 0.03
"""Half-width of ``top_region``: a bottle standing in the collar has its centre
within 1.2 cm of the middle; one perched on a wall, at least 4 cm off."""


def wine_rack() -> str:
    """The wine rack: a wooden frame with X-braced sides and a top board with a bottle well.

    Below, two bottle slots per level between corner posts and centre pegs; the
    posts carry a solid board over the top rails. In the board's middle a low square
    collar holds one bottle upright, as LIBERO's rack holds its bottle in a narrow
    slot: where the bottle goes is one spot, not the whole board. ``top_region`` is a
    thin box inside the collar whose top face is the board's top surface.
    """
    m = Mjcf("wine_rack")
    px, py = RACK_DEPTH / 2 - 0.01, RACK_WIDTH / 2 - 0.01
    for ix, sx in (("front", 1), ("back", -1)):
        for iy, sy in (("left", -1), ("right", 1)):
            x, y = sx * px, sy * py
            m.box(
                m.obj,
                f"post_{ix}_{iy}",
                (x - 0.01, y - 0.01, 0),
                (x + 0.01, y + 0.01, RACK_RAIL_TOP),
                WOOD_LIGHT,
                0.15,
            )
        x = sx * px
        for level, zc in (("base", 0.01), ("low", 0.045), ("top", RACK_RAIL_TOP - 0.01)):
            m.box(
                m.obj,
                f"rail_{ix}_{level}",
                (x - 0.01, -py + 0.01, zc - 0.01),
                (x + 0.01, py - 0.01, zc + 0.01),
                WOOD,
                0.1,
            )
        m.box(
            m.obj,
            f"peg_{ix}_low",
            (x - 0.01, -0.005, 0.055),
            (x + 0.01, 0.005, 0.069),
            WOOD_LIGHT,
            0.01,
        )
    for iy, sy in (("left", -1), ("right", 1)):
        y = sy * py
        for level, zc in (("base", 0.01), ("top", RACK_RAIL_TOP - 0.01)):
            m.box(
                m.obj,
                f"side_{iy}_{level}",
                (-px + 0.01, y - 0.01, zc - 0.01),
                (px - 0.01, y + 0.01, zc + 0.01),
                WOOD,
                0.1,
            )
        for i, (z_a, z_b) in enumerate(((0.02, 0.13), (0.13, 0.02))):
            m.geom(
                m.obj,
                f"brace_{iy}_{i}",
                "box",
                (0.006, 0.005),
                WOOD_LIGHT,
                0.04,
                fromto=fmt((-px + 0.01, y, z_a, px - 0.01, y, z_b)),
            )
    hx, hy = RACK_DEPTH / 2, RACK_WIDTH / 2
    m.box(m.obj, "top_board", (-hx, -hy, RACK_RAIL_TOP), (hx, hy, RACK_HEIGHT), WOOD_FRONT, 0.4)
    a, t, top = RACK_WELL_HALF, RACK_WELL_WALL, RACK_HEIGHT + RACK_WELL_HEIGHT
    for name, lo, hi in (
        ("well_back", (-a - t, -a - t, RACK_HEIGHT), (-a, a + t, top)),
        ("well_front", (a, -a - t, RACK_HEIGHT), (a + t, a + t, top)),
        ("well_left", (-a, -a - t, RACK_HEIGHT), (a, -a, top)),
        ("well_right", (-a, a, RACK_HEIGHT), (a, a + t, top)),
    ):
        m.box(m.obj, name, lo, hi, WOOD, 0.02)
    r = RACK_WELL_REGION
    m.region(m.obj, "top_region", (-r, -r, RACK_HEIGHT - 0.02), (r, r, RACK_HEIGHT))
    return m.xml(top, 0.18)


CATEGORIES: dict[str, Category] = {
    "wooden_cabinet": Category(
        ObjectInfo(
            "wooden_cabinet",
            sites=("top_side", "top_region", "middle_region", "bottom_region"),
            articulations=tuple(
                _drawer_articulation(level) for level in ("top", "middle", "bottom")
            ),
            parts={
                **{f"{lv}_drawer": (f"{lv}_drawer",) for lv in ("top", "middle", "bottom")},
                # what shows of a closed drawer: its front panel and handle
                **{
                    f"{lv}_drawer_front": (f"{lv}_drawer_front", f"{lv}_drawer_handle")
                    for lv in ("top", "middle", "bottom")
                },
            },
            footprint=faced_footprint((HANDLE_X + 0.007, CAB_WIDTH / 2), FRONT_AS_LIBERO),
            height=CAB_HEIGHT,
        ),
        wooden_cabinet,
    ),
    "wine_rack": Category(
        ObjectInfo(
            "wine_rack",
            sites=("top_region",),
            footprint=(RACK_DEPTH / 2, RACK_WIDTH / 2),
            height=RACK_HEIGHT + RACK_WELL_HEIGHT,
        ),
        wine_rack,
    ),
}
"""The categories this module builds."""
