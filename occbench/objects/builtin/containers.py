"""Bowls, plates, mugs and the storage box: round walls made of tilted box segments."""

from __future__ import annotations

from occbench.objects.base import ObjectInfo
from occbench.objects.builtin.mjcf import Category, Mjcf

BOWL_BLACK = (0.05, 0.05, 0.06, 1)
PLATE_WHITE = (0.95, 0.95, 0.92, 1)
PLATE_RIM = (0.78, 0.84, 0.95, 1)
MUG_WHITE = (0.96, 0.96, 0.94, 1)
MUG_YELLOW = (0.98, 0.78, 0.08, 1)
BOX_WHITE = (0.93, 0.93, 0.92, 1)
BOX_LID = (0.82, 0.82, 0.84, 1)
BOX_GRIP = (0.35, 0.35, 0.38, 1)

BOWL_RIM_RADIUS = 0.058
BOWL_HEIGHT = 0.05
BOWL_WALL = 0.005
BOWL_SEGMENTS = 16


def bowl() -> str:
    """The black bowl: a foot disc and a flared wall of 16 segments (grasp the rim wall)."""
    m = Mjcf("akita_black_bowl")
    m.cylinder(m.obj, "foot", 0.040, (0.0, 0.008), BOWL_BLACK, 0.06)
    m.ring(
        m.obj,
        "wall",
        BOWL_SEGMENTS,
        bottom=(0.036, 0.004),
        top=(BOWL_RIM_RADIUS, BOWL_HEIGHT - 0.0011),
        thickness=BOWL_WALL,
        rgba=BOWL_BLACK,
        mass=0.14,
    )
    return m.xml(BOWL_HEIGHT, 0.062)


PLATE_RADIUS = 0.069  # LIBERO's plate is 13.7 cm across
PLATE_HEIGHT = 0.02


def plate() -> str:
    """The plate, made to LIBERO's size: a flat disc and a low, wide rim in a pale blue tint."""
    m = Mjcf("plate")
    m.cylinder(m.obj, "base", 0.048, (0.0, 0.006), PLATE_WHITE, 0.15)
    m.ring(
        m.obj,
        "rim",
        24,
        bottom=(0.047, 0.003),
        top=(PLATE_RADIUS - 0.002, PLATE_HEIGHT - 0.0019),
        thickness=0.004,
        rgba=PLATE_RIM,
        mass=0.15,
    )
    return m.xml(PLATE_HEIGHT, PLATE_RADIUS + 0.004)


MUG_RADIUS = 0.035
MUG_HEIGHT = 0.09
MUG_WALL = 0.005
MUG_SEGMENTS = 12
MUG_BAND = 0.07


def mug() -> str:
    """The white mug with a yellow rim band and a yellow C handle on its +y side."""
    m = Mjcf("white_yellow_mug")
    m.cylinder(m.obj, "base", MUG_RADIUS - MUG_WALL, (0.0, 0.008), MUG_WHITE, 0.04)
    r = MUG_RADIUS - MUG_WALL / 2
    m.ring(m.obj, "wall", MUG_SEGMENTS, (r, 0.002), (r, MUG_BAND), MUG_WALL, MUG_WHITE, 0.14)
    m.ring(m.obj, "band", MUG_SEGMENTS, (r, MUG_BAND), (r, MUG_HEIGHT), MUG_WALL, MUG_YELLOW, 0.04)
    for name, a, b in (
        ("handle_top", (0, MUG_RADIUS - 0.002, 0.072), (0, 0.056, 0.068)),
        ("handle_side", (0, 0.058, 0.064), (0, 0.058, 0.030)),
        ("handle_bottom", (0, 0.056, 0.026), (0, MUG_RADIUS - 0.002, 0.022)),
    ):
        m.geom(m.obj, name, "capsule", (0.006,), MUG_YELLOW, 0.01, fromto=_fromto(a, b))
    return m.xml(MUG_HEIGHT, 0.065)


BOX_DEPTH = 0.12
BOX_WIDTH = 0.28
BOX_HEIGHT = 0.28


def storage_box() -> str:
    """The closed white storage box (an occluder): body, grey lid and two end grips."""
    m = Mjcf("white_storage_box")
    hx, hy = BOX_DEPTH / 2, BOX_WIDTH / 2
    lid = 0.03
    m.box(
        m.obj,
        "body",
        (-hx + 0.003, -hy + 0.003, 0),
        (hx - 0.003, hy - 0.003, BOX_HEIGHT - lid),
        BOX_WHITE,
        2.0,
    )
    m.box(m.obj, "lid", (-hx, -hy, BOX_HEIGHT - lid), (hx, hy, BOX_HEIGHT), BOX_LID, 0.3)
    for side, sign in (("left", -1), ("right", 1)):
        y0 = sign * (hy - 0.003)
        m.box(
            m.obj,
            f"grip_{side}",
            (-0.035, min(y0, y0 + sign * 0.004), 0.19),
            (0.035, max(y0, y0 + sign * 0.004), 0.215),
            BOX_GRIP,
            0.01,
        )
    m.region(
        m.obj,
        "top_side",
        (-hx + 0.01, -hy + 0.01, BOX_HEIGHT - 0.02),
        (hx - 0.01, hy - 0.01, BOX_HEIGHT),
    )
    return m.xml(BOX_HEIGHT, 0.16)


def _fromto(a: tuple[float, ...], b: tuple[float, ...]) -> str:
    return " ".join(f"{v:.6g}" for v in (*a, *b))


CATEGORIES: dict[str, Category] = {
    "akita_black_bowl": Category(
        ObjectInfo("akita_black_bowl", footprint=(0.062, 0.062), height=BOWL_HEIGHT), bowl
    ),
    "plate": Category(
        ObjectInfo(
            "plate", footprint=(PLATE_RADIUS + 0.003, PLATE_RADIUS + 0.003), height=PLATE_HEIGHT
        ),
        plate,
    ),
    "white_yellow_mug": Category(
        ObjectInfo("white_yellow_mug", footprint=(0.038, 0.065), height=MUG_HEIGHT), mug
    ),
    "white_storage_box": Category(
        ObjectInfo(
            "white_storage_box",
            sites=("top_side",),
            footprint=(BOX_DEPTH / 2, BOX_WIDTH / 2 + 0.002),
            height=BOX_HEIGHT,
        ),
        storage_box,
    ),
}
"""The categories this module builds."""
