"""Kitchen appliance fixtures: the microwave (hinged door) and the flat stove (turn knob).

Both are modelled with their fronts at local +x and turned inside their objects to
face as LIBERO's do at yaw 0. The microwave (turned by ``FRONT_AS_LIBERO``: its
front faces local -y, as LIBERO's) has its door hinged about +z at its front left
corner; a negative angle swings the door out. The stove (turned by ``STOVE_FACING``,
half a turn: its knob on the local -x side, as LIBERO's knob sits at the -x end of
its stove) has its knob turn about +z on an edge of its top; its ``ref`` is -0.005,
inside the off range, so a freshly reset stove reads off.
"""

from __future__ import annotations

import mujoco
import numpy as np

from occbench.objects.base import Articulation, ObjectInfo, joint_value
from occbench.objects.builtin.mjcf import FRONT_AS_LIBERO, Category, Mjcf, faced_footprint, fmt

SHELL = (0.84, 0.84, 0.82, 1)
PANEL = (0.25, 0.25, 0.27, 1)
DOOR_FRAME = (0.12, 0.12, 0.13, 1)
WINDOW = (0.02, 0.02, 0.03, 1)
STEEL = (0.78, 0.78, 0.80, 1)
BUTTON = (0.55, 0.75, 0.55, 1)
TURNTABLE = (0.70, 0.75, 0.78, 1)

STOVE_FACING = 3.141592653589793
"""The stove's turn inside its object: its knob towards local -x, where LIBERO's is."""

MW_DEPTH = 0.22
MW_WIDTH = 0.30
MW_HEIGHT = 0.20
MW_WALL = 0.01
MW_PARTITION_Y = 0.06
"""y of the cavity's right wall; the control panel sits between it and the right side."""


def microwave() -> str:
    """The microwave: shell, cavity with turntable, control panel and a hinged black door."""
    m = Mjcf("microwave", facing=FRONT_AS_LIBERO)
    hx, hy, h, t = MW_DEPTH / 2, MW_WIDTH / 2, MW_HEIGHT, MW_WALL
    m.box(m.obj, "floor", (-hx, -hy, 0), (hx, hy, 0.012), SHELL, 0.8)
    m.box(m.obj, "roof", (-hx, -hy, h - 0.012), (hx, hy, h), SHELL, 0.6)
    m.box(m.obj, "side_left", (-hx, -hy, 0.012), (hx, -hy + t, h - 0.012), SHELL, 0.4)
    m.box(m.obj, "side_right", (-hx, hy - t, 0.012), (hx, hy, h - 0.012), SHELL, 0.4)
    m.box(m.obj, "back", (-hx, -hy + t, 0.012), (-hx + t, hy - t, h - 0.012), SHELL, 0.4)
    py = MW_PARTITION_Y
    m.box(m.obj, "partition", (-hx + t, py, 0.012), (hx - t, py + t, h - 0.012), SHELL, 0.2)
    m.box(m.obj, "panel", (hx - t, py, 0.012), (hx, hy - t, h - 0.012), PANEL, 0.1)
    for i, z in enumerate((0.15, 0.13, 0.11)):
        m.box(
            m.obj,
            f"button_{i}",
            (hx, 0.085, z - 0.006),
            (hx + 0.003, 0.125, z + 0.006),
            BUTTON,
            0.002,
        )
    m.geom(
        m.obj,
        "dial",
        "cylinder",
        (0.014,),
        STEEL,
        0.005,
        fromto=fmt((hx, 0.105, 0.06, hx + 0.008, 0.105, 0.06)),
    )
    m.cylinder(
        m.obj, "turntable", 0.07, (0.012, 0.018), TURNTABLE, 0.1, xy=(0.0, (-hy + t + py) / 2)
    )

    door = m.body(m.obj, "door", (hx + 0.001, -hy, 0))
    m.joint(
        door,
        "microwave_joint",
        "hinge",
        (0, 0, 1),
        range="-2.3 0",
        damping="0.4",
        frictionloss="0.03",
        armature="0.005",
    )
    width = py + t + hy
    m.box(door, "door_frame", (0, 0.002, 0.006), (0.014, width, h - 0.006), DOOR_FRAME, 0.3)
    m.box(door, "door_window", (0.014, 0.025, 0.04), (0.016, width - 0.045, h - 0.04), WINDOW, 0.01)
    grip_y, grip_x = width - 0.02, 0.044
    for i, z in enumerate((0.055, 0.145)):
        m.box(
            door,
            f"door_post_{i}",
            (0.014, grip_y - 0.005, z - 0.005),
            (grip_x, grip_y + 0.005, z + 0.005),
            STEEL,
            0.005,
        )
    m.geom(
        door,
        "door_handle",
        "capsule",
        (0.008,),
        STEEL,
        0.02,
        fromto=fmt((grip_x, grip_y, 0.045, grip_x, grip_y, 0.155)),
    )
    m.region(
        m.obj,
        "heating_region",
        (-hx + t + 0.005, -hy + t + 0.005, 0.012),
        (hx - 0.015, py - 0.005, 0.14),
    )
    return m.xml(MW_HEIGHT, 0.225)


STOVE_SIZE = 0.20
STOVE_TOP = 0.03
BURNER_XY = (-0.02, -0.015)
BURNER_RADIUS = 0.055
KNOB_XY = (0.072, 0.062)
STOVE_HEIGHT = STOVE_TOP + 0.001 + 0.028
BURNER_OFF = (0.28, 0.28, 0.30, 1.0)
BURNER_ON = (1.0, 0.32, 0.05, 1.0)


def flat_stove() -> str:
    """The flat stove: dark base, black glass top, one burner disc, one lever knob."""
    m = Mjcf("flat_stove", facing=STOVE_FACING)
    hs = STOVE_SIZE / 2
    m.box(m.obj, "base", (-hs, -hs, 0), (hs, hs, STOVE_TOP - 0.006), (0.22, 0.22, 0.24, 1), 1.2)
    m.box(
        m.obj,
        "glass",
        (-hs + 0.002, -hs + 0.002, STOVE_TOP - 0.006),
        (hs - 0.002, hs - 0.002, STOVE_TOP),
        (0.03, 0.03, 0.035, 1),
        0.3,
    )
    burner = m.body(m.obj, "burner", (*BURNER_XY, STOVE_TOP))
    m.cylinder(burner, "burner", BURNER_RADIUS, (0.0, 0.003), BURNER_OFF, 0.05)

    knob = m.body(m.obj, "knob", (*KNOB_XY, STOVE_TOP + 0.001))
    m.joint(
        knob,
        "knob_joint",
        "hinge",
        (0, 0, 1),
        range="-0.5 2.2",
        ref="-0.005",
        damping="0.02",
        frictionloss="0.004",
        armature="0.001",
    )
    m.cylinder(knob, "knob", 0.014, (0.0, 0.016), STEEL, 0.02)
    m.box(knob, "knob_lever", (-0.004, -0.022, 0.016), (0.004, 0.022, 0.028), STEEL, 0.01)
    m.box(
        knob,
        "knob_mark",
        (-0.0045, 0.012, 0.022),
        (0.0045, 0.020, 0.0285),
        (0.8, 0.1, 0.1, 1),
        0.001,
    )
    burner_top = STOVE_TOP + 0.003
    m.region(
        m.obj,
        "cook_region",
        (BURNER_XY[0] - BURNER_RADIUS, BURNER_XY[1] - BURNER_RADIUS, burner_top - 0.02),
        (BURNER_XY[0] + BURNER_RADIUS, BURNER_XY[1] + BURNER_RADIUS, burner_top),
    )
    return m.xml(STOVE_HEIGHT, 0.15)


KNOB = Articulation(
    joint="knob_joint",
    kind="turn",
    on_range=(0.5, 2.1),
    off_range=(-0.01, -0.001),
    on_below=False,
    on_threshold=0.5,
    off_threshold=0.0,
    sites=("cook_region",),
)


def refresh_stove(instance: str, model: object, data: object) -> None:
    """Paint the burner glowing red-orange while the knob is on, dark grey otherwise."""
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{instance}_burner")
    on = KNOB.is_on(joint_value(data, model, f"{instance}_{KNOB.joint}"))
    model.geom_rgba[gid] = np.asarray(BURNER_ON if on else BURNER_OFF)


CATEGORIES: dict[str, Category] = {
    "microwave": Category(
        ObjectInfo(
            "microwave",
            sites=("heating_region",),
            articulations=(
                Articulation(
                    joint="microwave_joint",
                    kind="open",
                    on_range=(-2.094, -1.3),
                    off_range=(-0.005, 0.0),
                    on_below=True,
                    on_threshold=-1.3,
                    off_threshold=-0.005,
                    sites=("heating_region",),
                ),
            ),
            parts={"door": ("door",)},
            footprint=faced_footprint((MW_DEPTH / 2 + 0.052, MW_WIDTH / 2), FRONT_AS_LIBERO),
            height=MW_HEIGHT,
        ),
        microwave,
    ),
    "flat_stove": Category(
        ObjectInfo(
            "flat_stove",
            sites=("cook_region",),
            articulations=(KNOB,),
            parts={"knob": ("knob",), "burner": ("burner",)},
            footprint=(STOVE_SIZE / 2, STOVE_SIZE / 2),
            height=STOVE_HEIGHT,
        ),
        flat_stove,
        refresh_stove,
    ),
}
"""The categories this module builds."""
