"""Names of a compiled scene resolved to MuJoCo ids, once, so predicates are array lookups.

The index is plain data about the model; it holds no simulator state. Predicates
take it together with ``MjModel``/``MjData``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from occbench.bddl import Region
from occbench.objects.base import Articulation, ObjectInfo
from occbench.scene.errors import SceneError

TABLE_TOP_Z = 0.90


@dataclass(frozen=True)
class InstanceIndex:
    """One object instance (or the workspace table) in the compiled model.

    Attributes:
        name: the BDDL instance name.
        category: its BDDL category.
        fixture: True for fixtures (no free joint).
        ordinal: the number that ``SceneIndex.geom_owner`` uses for it.
        root_body: id of its root body; its origin is the object's position.
        bodies: ids of every body in its subtree.
        free_qpos: qpos address of its free joint, or -1.
        free_qvel: dof address of its free joint, or -1.
        info: the library's facts about the category (None for the table).
    """

    name: str
    category: str
    fixture: bool
    ordinal: int
    root_body: int
    bodies: tuple[int, ...]
    free_qpos: int = -1
    free_qvel: int = -1
    info: ObjectInfo | None = None


@dataclass(frozen=True)
class SiteIndex:
    """A region that is a site inside an object: ``<instance>_<site>``."""

    key: str
    site_id: int
    owner: str
    site: str


@dataclass(frozen=True)
class JointIndex:
    """An articulated joint with its predicate thresholds."""

    owner: str
    articulation: Articulation
    qpos: int


@dataclass(frozen=True)
class SceneIndex:
    """Everything predicates and placement need to find by name."""

    instances: Mapping[str, InstanceIndex]
    geom_owner: np.ndarray
    sites: Mapping[str, SiteIndex]
    joints: tuple[JointIndex, ...]
    table_regions: Mapping[str, Region]
    workspace: str
    aliases: Mapping[str, str] = field(default_factory=dict)
    workspace_origin: tuple[float, float, float] = (0.0, 0.0, TABLE_TOP_Z)
    """Where table regions' ranges start (x, y) and the workspace surface's height (z)."""

    def instance(self, name: str) -> InstanceIndex:
        """The instance called ``name`` (workspace aliases such as ``main_table`` included)."""
        name = self.aliases.get(name, name)
        try:
            return self.instances[name]
        except KeyError:
            raise SceneError(f"no object instance named {name!r} in the scene") from None

    def joints_of(self, name: str, kind: str) -> tuple[JointIndex, ...]:
        """Joints of ``kind`` an articulation predicate on ``name`` reads.

        ``name`` is an instance (all its joints of that kind) or a site key such as
        ``wooden_cabinet_1_bottom_region`` (only the joint holding that site).
        """
        if name in self.sites:
            site = self.sites[name]
            found = tuple(
                j
                for j in self.joints
                if j.owner == site.owner
                and j.articulation.kind == kind
                and site.site in j.articulation.sites
            )
        else:
            owner = self.instance(name).name
            found = tuple(
                j for j in self.joints if j.owner == owner and j.articulation.kind == kind
            )
        if not found:
            raise SceneError(f"{name!r} has no {kind!r} articulation")
        return found


def subtree_bodies(model: mujoco.MjModel, root: int) -> tuple[int, ...]:
    """Ids of ``root`` and every body below it."""
    bodies = [root]
    for b in range(root + 1, model.nbody):
        if model.body_parentid[b] in bodies:
            bodies.append(b)
    return tuple(bodies)


def name2id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """A MuJoCo id by name, with a SceneError that names what is missing."""
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise SceneError(f"the compiled model has no {kind.name[6:].lower()} named {name!r}")
    return int(i)


def free_joint(model: mujoco.MjModel, joints: Sequence[str]) -> int:
    """The id of the free joint among an object's ``joints`` (its first joint if none is free).

    robosuite lists an object's own joints (a movable cabinet's drawer slides) before the
    free joint it adds, so the free joint is found by type, not by place.
    """
    ids = [name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in joints]
    free = [j for j in ids if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    return free[0] if free else ids[0]
