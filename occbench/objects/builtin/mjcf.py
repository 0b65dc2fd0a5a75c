"""Small helpers that build one object's MJCF tree on ``xml.etree``.

Every object is laid out the way robosuite's ``MujocoXMLObject`` expects::

    <mujoco><worldbody><body><body name="object"> geoms, bodies, joints, sites </body>
    <site name="bottom_site"/><site name="top_site"/><site name="horizontal_radius_site"/>
    </body></worldbody></mujoco>

All geoms are ``group="1"`` (rendered) and collide: one geom is both the visual and
the collision shape. robosuite's world compiles with ``inertiagrouprange="0 0"``,
which would make group-1 geoms massless, so :meth:`Mjcf.xml` compiles the object
alone once and writes each body's mass and inertia as an explicit ``<inertial>``.
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import mujoco
from robosuite.models.objects import MujocoXMLObject

from occbench.objects.base import ObjectInfo

Vec = Sequence[float]

GRIP_FRICTION = "1 0.005 0.0001"
"""Friction of every geom: sliding, torsional, rolling."""
SITE_GROUP = "3"
"""Group of helper and region sites; hidden by MuJoCo's default site groups."""
FREE_JOINT = {"type": "free", "damping": "0.0005", "name": "joint0"}
"""The free joint robosuite appends to a movable object's root body."""


def fmt(values: Iterable[float]) -> str:
    """Numbers as an MJCF attribute string."""
    return " ".join(f"{float(v):.6g}" for v in values)


FRONT_AS_LIBERO = -math.pi / 2
"""The turn about z that gives a fixture modelled with its front at local +x LIBERO's
facing: LIBERO's cabinets and microwave face their local -y, so one ``:yaw_rotation``
turns both libraries' fixtures the same way."""


def faced_footprint(footprint: tuple[float, float], facing: float) -> tuple[float, float]:
    """Half-extents (x, y) of a footprint modelled at yaw 0 once turned by ``facing``."""
    c, s = abs(math.cos(facing)), abs(math.sin(facing))
    hx, hy = footprint
    return (round(hx * c + hy * s, 9), round(hx * s + hy * c, 9))


class Mjcf:
    """One object's MJCF tree; hands out geoms, bodies, joints and sites with unique names.

    ``facing``: a turn about z of everything inside the object (radians), so that an
    object modelled with its front at +x faces as LIBERO's own does at yaw 0.
    """

    def __init__(self, model: str, facing: float = 0.0) -> None:
        self.root = ET.Element("mujoco", model=model)
        ET.SubElement(self.root, "compiler", angle="radian", autolimits="true")
        worldbody = ET.SubElement(self.root, "worldbody")
        self._outer = ET.SubElement(worldbody, "body", name="outer")
        self._object = ET.SubElement(self._outer, "body", name="object")
        self.obj = self._object
        if facing:  # robosuite turns the object body itself (set_euler): turn one inside it
            quat = (math.cos(facing / 2), 0, 0, math.sin(facing / 2))
            self.obj = ET.SubElement(self._object, "body", name="facing", quat=fmt(quat))
        self._names: set[tuple[str, str]] = set()

    def _claim(self, kind: str, name: str) -> str:
        if (kind, name) in self._names:
            raise ValueError(f"duplicate {kind} name {name!r}")
        self._names.add((kind, name))
        return name

    def body(self, parent: ET.Element, name: str, pos: Vec = (0, 0, 0)) -> ET.Element:
        """A child body of ``parent`` at ``pos``."""
        return ET.SubElement(parent, "body", name=self._claim("body", name), pos=fmt(pos))

    def geom(
        self,
        parent: ET.Element,
        name: str,
        gtype: str,
        size: Vec,
        rgba: Vec,
        mass: float,
        pos: Vec | None = None,
        **attrs: str,
    ) -> ET.Element:
        """A visible, colliding geom (``attrs`` adds e.g. ``fromto``, ``xyaxes``, ``euler``)."""
        el = ET.SubElement(
            parent,
            "geom",
            name=self._claim("geom", name),
            type=gtype,
            size=fmt(size),
            rgba=fmt(rgba),
            mass=f"{mass:.6g}",
            group="1",
            contype="1",
            conaffinity="1",
            friction=GRIP_FRICTION,
        )
        if pos is not None:
            el.set("pos", fmt(pos))
        for key, value in attrs.items():
            el.set(key, value)
        return el

    def box(
        self, parent: ET.Element, name: str, lo: Vec, hi: Vec, rgba: Vec, mass: float
    ) -> ET.Element:
        """An axis-aligned box between corners ``lo`` and ``hi``."""
        centre = [(a + b) / 2 for a, b in zip(lo, hi, strict=True)]
        half = [(b - a) / 2 for a, b in zip(lo, hi, strict=True)]
        if min(half) <= 0:
            raise ValueError(f"box {name!r} has an empty extent: {lo} {hi}")
        return self.geom(parent, name, "box", half, rgba, mass, pos=centre)

    def cylinder(
        self,
        parent: ET.Element,
        name: str,
        radius: float,
        z: tuple[float, float],
        rgba: Vec,
        mass: float,
        xy: Vec = (0, 0),
    ) -> ET.Element:
        """A vertical cylinder of ``radius`` spanning heights ``z``."""
        return self.geom(
            parent,
            name,
            "cylinder",
            (radius, (z[1] - z[0]) / 2),
            rgba,
            mass,
            pos=(xy[0], xy[1], (z[0] + z[1]) / 2),
        )

    def joint(self, parent: ET.Element, name: str, jtype: str, axis: Vec, **attrs: str) -> None:
        """A hinge or slide joint of ``parent`` (``attrs``: range, damping, pos, ref...)."""
        el = ET.SubElement(
            parent, "joint", name=self._claim("joint", name), type=jtype, axis=fmt(axis)
        )
        el.set("limited", "true")
        for key, value in attrs.items():
            el.set(key, value)

    def region(self, parent: ET.Element, name: str, lo: Vec, hi: Vec) -> None:
        """A region site: an invisible box, corners ``lo``/``hi``.

        LIBERO's convention: a site that things go *in* (a drawer) is the volume
        itself; a site that things go *on* (``top_side``) is a thin box whose top
        face is the supporting surface, so an object resting there sits at
        ``size_z`` above the site centre.
        """
        centre = [(a + b) / 2 for a, b in zip(lo, hi, strict=True)]
        half = [(b - a) / 2 for a, b in zip(lo, hi, strict=True)]
        ET.SubElement(
            parent,
            "site",
            name=self._claim("site", name),
            type="box",
            pos=fmt(centre),
            size=fmt(half),
            rgba="0 0 0 0",
            group=SITE_GROUP,
        )

    def ring(
        self,
        parent: ET.Element,
        prefix: str,
        count: int,
        bottom: tuple[float, float],
        top: tuple[float, float],
        thickness: float,
        rgba: Vec,
        mass: float,
        phase: float = 0.0,
    ) -> None:
        """A wall of ``count`` box segments from (radius, z) ``bottom`` to ``top``.

        Each segment is tilted outward by the wall's slope and is wide enough to
        close the polygon at its larger radius; ``mass`` is the whole ring's.
        """
        (r0, z0), (r1, z1) = bottom, top
        length = math.hypot(r1 - r0, z1 - z0)
        tilt = math.atan2(r1 - r0, z1 - z0)
        half_width = max(r0, r1) * math.tan(math.pi / count) + thickness / 2
        r_mid, z_mid = (r0 + r1) / 2, (z0 + z1) / 2
        for i in range(count):
            phi = phase + 2 * math.pi * i / count
            c, s = math.cos(phi), math.sin(phi)
            x_axis = (math.cos(tilt) * c, math.cos(tilt) * s, -math.sin(tilt))
            y_axis = (-s, c, 0.0)
            self.geom(
                parent,
                f"{prefix}{i}",
                "box",
                (thickness / 2, half_width, length / 2),
                rgba,
                mass / count,
                pos=(r_mid * c, r_mid * s, z_mid),
                xyaxes=fmt((*x_axis, *y_axis)),
            )

    def xml(self, height: float, radius: float) -> str:
        """The finished MJCF text: helper sites added, explicit inertials written."""
        for name, pos in (
            ("bottom_site", (0, 0, 0)),
            ("top_site", (0, 0, height)),
            ("horizontal_radius_site", (radius, radius, 0)),
        ):
            ET.SubElement(
                self._outer,
                "site",
                name=self._claim("site", name),
                pos=fmt(pos),
                size="0.002",
                rgba="0 0 0 0",
                group=SITE_GROUP,
            )
        self._write_inertials()
        return ET.tostring(self.root, encoding="unicode")

    def _write_inertials(self) -> None:
        model = mujoco.MjModel.from_xml_string(ET.tostring(self.root, encoding="unicode"))
        for body in self._object.iter("body"):
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body.get("name"))
            inertial = ET.Element(
                "inertial",
                pos=fmt(model.body_ipos[bid]),
                quat=fmt(model.body_iquat[bid]),
                mass=f"{model.body_mass[bid]:.6g}",
                diaginertia=fmt(model.body_inertia[bid]),
            )
            body.insert(0, inertial)


@dataclass(frozen=True)
class Category:
    """A built-in category: its metadata, its MJCF generator and its visual refresher."""

    info: ObjectInfo
    make: Callable[[], str]
    refresh: Callable[[str, object, object], None] | None = None


def to_object(xml_text: str, instance: str, *, fixture: bool) -> MujocoXMLObject:
    """A robosuite object named ``instance`` from MJCF text (free joint unless a fixture)."""
    handle = tempfile.NamedTemporaryFile("w", suffix=".xml", delete=False)
    try:
        with handle:
            handle.write(xml_text)
        return MujocoXMLObject(
            handle.name,
            name=instance,
            joints=None if fixture else [dict(FREE_JOINT)],
            obj_type="all",
            duplicate_collision_geoms=False,
        )
    finally:
        os.unlink(handle.name)
