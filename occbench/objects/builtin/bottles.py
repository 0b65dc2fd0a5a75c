"""Tall round movables: the wine bottle and the moka pot, stacks of cylinders."""

from __future__ import annotations

from occbench.objects.base import ObjectInfo
from occbench.objects.builtin.mjcf import Category, Mjcf, fmt

GLASS_GREEN = (0.06, 0.30, 0.12, 1)
LABEL_CREAM = (0.93, 0.88, 0.70, 1)
FOIL_RED = (0.55, 0.05, 0.10, 1)
ALUMINIUM = (0.66, 0.67, 0.70, 1)
ALUMINIUM_DARK = (0.48, 0.49, 0.52, 1)
HANDLE_BLACK = (0.04, 0.04, 0.04, 1)

BOTTLE_RADIUS = 0.034
BOTTLE_HEIGHT = 0.30


def wine_bottle() -> str:
    """The dark green wine bottle: body with a cream label, shoulder, neck and red foil cap."""
    m = Mjcf("wine_bottle")
    r = BOTTLE_RADIUS
    m.cylinder(m.obj, "body_low", r, (0.0, 0.07), GLASS_GREEN, 0.17)
    m.cylinder(m.obj, "label", r, (0.07, 0.15), LABEL_CREAM, 0.13)
    m.cylinder(m.obj, "body_high", r, (0.15, 0.195), GLASS_GREEN, 0.05)
    m.geom(m.obj, "shoulder", "ellipsoid", (r, r, 0.035), GLASS_GREEN, 0.03, pos=(0, 0, 0.195))
    m.cylinder(m.obj, "neck", 0.0125, (0.215, 0.265), GLASS_GREEN, 0.012)
    m.cylinder(m.obj, "cap", 0.0145, (0.255, BOTTLE_HEIGHT), FOIL_RED, 0.008)
    return m.xml(BOTTLE_HEIGHT, r + 0.002)


MOKA_RADIUS = 0.034
MOKA_HEIGHT = 0.143


def moka_pot() -> str:
    """The aluminium moka pot: boiler, waist, upper jug with spout, domed lid, black handle."""
    m = Mjcf("moka_pot")
    m.cylinder(m.obj, "boiler", MOKA_RADIUS, (0.0, 0.055), ALUMINIUM, 0.13)
    m.cylinder(m.obj, "waist", 0.026, (0.055, 0.068), ALUMINIUM_DARK, 0.02)
    m.cylinder(m.obj, "jug", 0.030, (0.068, 0.115), ALUMINIUM, 0.08)
    m.cylinder(m.obj, "jug_rim", MOKA_RADIUS, (0.115, 0.125), ALUMINIUM, 0.02)
    m.geom(
        m.obj, "lid", "ellipsoid", (0.031, 0.031, 0.009), ALUMINIUM_DARK, 0.015, pos=(0, 0, 0.125)
    )
    m.geom(m.obj, "lid_knob", "sphere", (0.008,), HANDLE_BLACK, 0.005, pos=(0, 0, 0.135))
    m.box(m.obj, "spout", (-0.008, -0.046, 0.112), (0.008, -0.030, 0.124), ALUMINIUM, 0.005)
    m.box(m.obj, "handle_arm", (-0.006, 0.030, 0.108), (0.006, 0.056, 0.118), HANDLE_BLACK, 0.007)
    m.geom(
        m.obj,
        "handle_grip",
        "capsule",
        (0.007,),
        HANDLE_BLACK,
        0.01,
        fromto=fmt((0, 0.056, 0.112, 0, 0.062, 0.050)),
    )
    return m.xml(MOKA_HEIGHT, 0.07)


CATEGORIES: dict[str, Category] = {
    "wine_bottle": Category(
        ObjectInfo("wine_bottle", footprint=(BOTTLE_RADIUS, BOTTLE_RADIUS), height=BOTTLE_HEIGHT),
        wine_bottle,
    ),
    "moka_pot": Category(
        ObjectInfo("moka_pot", footprint=(MOKA_RADIUS, 0.07), height=MOKA_HEIGHT), moka_pot
    ),
}
"""The categories this module builds."""
