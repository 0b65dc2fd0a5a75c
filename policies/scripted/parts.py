"""An object's parts found by their role, in any world: a drawer's handle, a door, a knob.

The built-in library and LIBERO's objects name their parts differently (the built-in
cabinet's ``bottom_drawer_handle`` geom, LIBERO's unnamed bar under ``cabinet_bottom``;
the built-in microwave's ``door`` body, LIBERO's ``microdoorroot``) and face different
ways (built-in fronts face local +x, LIBERO's local -y). So the plans never name a part:
they start from what the task file names (an articulated instance, a region site such
as ``wooden_cabinet_1_bottom_region``), take the joint the predicates read, and read the
moving body's collision geometry:

* a drawer is the body holding the region's site; it comes out along its slide joint
  (towards the open side of LIBERO's open range); its handle bar is the collision geom
  reaching furthest out along that direction, its front panel's top the body's top;
* a door is the body moved by the instance's open joint;
* a knob is the body moved by the instance's turn joint, its lever along the body's local y
  (both worlds' knobs are modelled so), its top the body's top.

Collision geoms are those that take part in contacts (``contype`` or ``conaffinity``
set); LIBERO's visual meshes take none.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from occbench.scene.view import SceneView

_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)


def geom_corners(view: SceneView, g: int) -> np.ndarray:
    """The 8 world corners of geom ``g``'s oriented bounding box (MuJoCo's ``geom_aabb``)."""
    model, data = view.model, view.data
    local = model.geom_aabb[g, :3] + _SIGNS * model.geom_aabb[g, 3:]
    return data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T


def body_geoms(view: SceneView, bodies: list[int] | tuple[int, ...], collision: bool) -> list[int]:
    """Geoms of ``bodies`` (only those that make contacts when ``collision``)."""
    model = view.model
    found = np.flatnonzero(np.isin(model.geom_bodyid, list(bodies)))
    if collision:
        found = [g for g in found if model.geom_contype[g] or model.geom_conaffinity[g]]
    return [int(g) for g in found]


def box_of(view: SceneView, geoms: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """World-axis bounding box (lo, hi) of ``geoms``."""
    if not geoms:
        raise KeyError("no geoms to bound")
    pts = np.vstack([geom_corners(view, g) for g in geoms])
    return pts.min(axis=0), pts.max(axis=0)


def instance_box(view: SceneView, name: str) -> tuple[np.ndarray, np.ndarray]:
    """World-axis bounding box of an instance's collision geoms (its whole subtree)."""
    return box_of(view, body_geoms(view, view.index.instance(name).bodies, collision=True))


def subtree(view: SceneView, body: int) -> list[int]:
    """``body`` and every body below it."""
    out = [body]
    for b in range(body + 1, view.model.nbody):
        if view.model.body_parentid[b] in out:
            out.append(b)
    return out


def joint_of(view: SceneView, name: str, kind: str) -> tuple[int, bool]:
    """MuJoCo id of the (first) ``kind`` joint a predicate on ``name`` reads, and its on_below."""
    j = view.index.joints_of(name, kind)[0]
    jid = int(np.flatnonzero(view.model.jnt_qposadr == j.qpos)[0])
    return jid, j.articulation.on_below


def joint_axis(view: SceneView, jid: int) -> np.ndarray:
    """A joint's axis in world coordinates."""
    body = view.model.jnt_bodyid[jid]
    return view.data.xmat[body].reshape(3, 3) @ view.model.jnt_axis[jid]


@dataclass(frozen=True)
class Handle:
    """A drawer's handle bar: its centre and its half thickness (a radius for a round bar)."""

    centre: np.ndarray
    radius: float


@dataclass(frozen=True)
class Drawer:
    """One drawer of a cabinet, read live.

    Attributes:
        region: the region key (``wooden_cabinet_1_bottom_region``).
        body: the drawer's body id.
        out: world unit vector the drawer moves along when it opens (its front's normal).
        travel: the slide joint's range (lo, hi); (-inf, inf) when unlimited.
    """

    region: str
    body: int
    out: np.ndarray
    travel: tuple[float, float] = (-np.inf, np.inf)

    def handle(self, view: SceneView) -> Handle:
        """The collision geom reaching furthest out along ``out``: the handle bar."""
        geoms = body_geoms(view, [self.body], collision=True)
        reach = [float(geom_corners(view, g) @ self.out @ np.ones(8) / 8) for g in geoms]
        g = geoms[int(np.argmax(reach))]
        depth = geom_corners(view, g) @ self.out
        return Handle(view.data.geom_xpos[g].copy(), float(depth.max() - depth.min()) / 2)

    def top(self, view: SceneView) -> float:
        """World z of the drawer's top (its front panel's top edge)."""
        return float(box_of(view, body_geoms(view, [self.body], collision=True))[1][2])


def drawer(view: SceneView, cabinet: str, level: str) -> Drawer:
    """The ``level`` drawer of ``cabinet`` (the body holding ``<cabinet>_<level>_region``)."""
    region = f"{cabinet}_{level}_region"
    site = view.index.sites[region].site_id
    jid, below = joint_of(view, region, "open")
    axis = joint_axis(view, jid)
    out = -axis if below else axis
    travel = (-np.inf, np.inf)
    if view.model.jnt_limited[jid]:
        travel = (float(view.model.jnt_range[jid][0]), float(view.model.jnt_range[jid][1]))
    return Drawer(region, int(view.model.site_bodyid[site]), out / np.linalg.norm(out), travel)


def region_half(view: SceneView, key: str, direction: np.ndarray) -> float:
    """Half extent of a region site's box along a world ``direction``."""
    _, rot, half = view.site(key)
    return float(np.abs(rot.T @ direction) @ half)


def door_box(view: SceneView, instance: str) -> tuple[np.ndarray, np.ndarray]:
    """World-axis bounding box of the body (and below) that an instance's open joint swings."""
    jid, _ = joint_of(view, instance, "open")
    return box_of(view, body_geoms(view, subtree(view, view.model.jnt_bodyid[jid]), True))


@dataclass(frozen=True)
class Knob:
    """A turn knob, read live.

    Attributes:
        axis: a point on its hinge axis (at the knob body's origin height).
        top: world z of its top; base: world z of its body's origin.
        lever: world unit vector along its lever.
        q: its joint value; lowest: the joint's lower limit (-inf when unlimited).
    """

    axis: np.ndarray
    top: float
    base: float
    lever: np.ndarray
    q: float
    lowest: float


def knob(view: SceneView, instance: str) -> Knob:
    """The knob an instance's turn joint moves (centre on its hinge, lever along local y)."""
    jid, _ = joint_of(view, instance, "turn")
    body = int(view.model.jnt_bodyid[jid])
    lo, hi = box_of(view, body_geoms(view, subtree(view, body), collision=True))
    rot = view.data.xmat[body].reshape(3, 3)
    anchor = view.data.xpos[body] + rot @ view.model.jnt_pos[jid]
    q = float(view.data.qpos[view.model.jnt_qposadr[jid]])
    limited = bool(view.model.jnt_limited[jid])
    lowest = float(view.model.jnt_range[jid][0]) if limited else -np.inf
    base = float(view.data.xpos[body][2])
    return Knob(anchor.copy(), float(hi[2]), base, rot[:, 1].copy(), q, lowest)


def body_by_name(view: SceneView, name: str) -> int:
    """A body id by full name (KeyError when missing)."""
    b = mujoco.mj_name2id(view.model, mujoco.mjtObj.mjOBJ_BODY, name)
    if b < 0:
        raise KeyError(f"no body named {name!r}")
    return int(b)


def footing(view: SceneView, name: str) -> np.ndarray:
    """An instance's bottom centre: its root's x, y and its collision geoms' lowest z.

    (A built-in object's root is its bottom centre; some of LIBERO's, the moka pot's, sit
    at their middle.)
    """
    lo, _ = instance_box(view, name)
    return np.array([*view.position(name)[:2], lo[2]])


def height(view: SceneView, name: str) -> float:
    """An instance's height: its collision geoms' world z extent."""
    lo, hi = instance_box(view, name)
    return float(hi[2] - lo[2])
