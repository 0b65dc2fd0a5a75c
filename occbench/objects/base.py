"""What an object provider gives the scene builder: categories, their metadata, their MJCF.

A provider turns a BDDL category name (``wooden_cabinet``) into a robosuite
``MujocoObject`` plus the facts the rest of occbench needs about it: which named
sites it carries (the regions a task file can target), which joints the
Open/Close and TurnOn/TurnOff predicates read, and which named parts can be a
task's critical cue. Providers are found through the entry-point group
``occbench.object_providers``; the builder never names one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from robosuite.models.objects import MujocoObject

from occbench.objects.errors import ObjectLibraryError


@dataclass(frozen=True)
class Articulation:
    """A joint that an articulation predicate reads, with LIBERO's thresholds.

    Attributes:
        joint: joint name inside the object, without the instance prefix.
        kind: ``"open"`` (Open/Close) or ``"turn"`` (TurnOn/TurnOff).
        on_range: values drawn for an ``Open``/``TurnOn`` init predicate.
        off_range: values drawn for a ``Close``/``TurnOff`` init predicate.
        on_below: True when "open/on" means a joint value below ``on_threshold``
            (drawers and doors that open towards negative values); False when it
            means at or above it (the stove knob).
        on_threshold: the open/on threshold on the joint value.
        off_threshold: the closed/off threshold on the joint value.
        sites: names of the object's sites whose state this joint is (the
            bottom drawer's joint for ``bottom_region``), so ``Open
            wooden_cabinet_1_bottom_region`` reads only that joint.
    """

    joint: str
    kind: Literal["open", "turn"]
    on_range: tuple[float, float]
    off_range: tuple[float, float]
    on_below: bool
    on_threshold: float
    off_threshold: float
    sites: tuple[str, ...] = ()

    def is_on(self, q: float) -> bool:
        """Open (or on) by LIBERO's rule for this joint."""
        return q < self.on_threshold if self.on_below else q >= self.on_threshold

    def is_off(self, q: float) -> bool:
        """Closed (or off) by LIBERO's rule for this joint."""
        return q > self.off_threshold if self.on_below else q < self.off_threshold


@dataclass(frozen=True)
class ObjectInfo:
    """Facts about one category.

    Attributes:
        category: the BDDL category name.
        sites: named regions the object carries (``top_region``, ``cook_region``...);
            in the MJCF each is a box site named ``<site>`` (robosuite prefixes it
            with ``<instance>_``), its ``size`` the region's half-extents.
        articulations: the joints Open/Close/TurnOn/TurnOff read.
        parts: named parts that can be a task's critical cue (``knob``,
            ``bottom_drawer``), each a tuple of body or geom names inside the object
            (unprefixed): a body brings every geom under it, a geom itself.
        footprint: half-extents (x, y) of the object's footprint on the table in
            its own frame, for collision-free placement.
        height: height of the object above its bottom, in metres.
        rotation: how the placement turns a movable instance, as LIBERO's samplers do:
            ``(axis, lo, hi)`` steps applied in order (see
            ``occbench.scene.placement.libero_quat``); empty: a yaw drawn from the
            region's ``:yaw_rotation`` (the built-in objects).
    """

    category: str
    sites: tuple[str, ...] = ()
    articulations: tuple[Articulation, ...] = ()
    parts: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    footprint: tuple[float, float] = (0.05, 0.05)
    height: float = 0.1
    rotation: tuple[tuple[str, float, float], ...] = ()


@runtime_checkable
class ObjectProvider(Protocol):
    """Something that makes objects by category."""

    name: str

    def categories(self) -> tuple[str, ...]:
        """The categories this provider can build."""
        ...

    def info(self, category: str) -> ObjectInfo:
        """Metadata of a category; raises ObjectLibraryError for an unknown one."""
        ...

    def build(self, category: str, instance: str, *, fixture: bool) -> MujocoObject:
        """A robosuite object named ``instance``.

        ``fixture=True``: no free joint (the builder places it before compiling);
        otherwise one free joint so it can be placed and moved.
        """
        ...

    def refresh_visuals(self, category: str, instance: str, model: object, data: object) -> None:
        """Update visual-only state from the physics (the stove's burner glow).

        ``model``/``data`` are ``mujoco.MjModel``/``mujoco.MjData``. Called after
        every control step and after a state is restored.
        """
        ...


def joint_value(data: object, model: object, joint: str) -> float:
    """The scalar position of a hinge or slide joint by its full name."""
    import mujoco

    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if jid < 0:
        raise ObjectLibraryError(f"no joint named {joint!r} in the model")
    return float(np.asarray(data.qpos)[model.jnt_qposadr[jid]])
