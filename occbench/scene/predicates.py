"""Goal predicates with LIBERO's semantics and thresholds, and ``evaluate()``.

Predicates take the scene index and the physics; they hold no state. ``evaluate``
is the only thing in occbench that decides success.

LIBERO's rules (field facts, section 1), kept so results compare:

- ``On(a, b)``, b an object: z_b <= z_a, a and b touch, horizontal distance < 0.03 m.
- ``On(a, site)``: a's offset in the site's frame lies inside the site's footprint
  and between size_z - 0.005 and size_z + 0.10 above the site centre; a touches
  the site's owner. A table region is a site on the table: footprint = one of
  its ranges, its top face the table top.
- ``In(a, site)``: a's position inside the site's box, with 1 cm slack below.
- ``Open``/``TurnOn``: any of the joints open/on; ``Close``/``TurnOff``: all closed/off.
- ``Up(a)``: world z >= 1.0.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import mujoco
import numpy as np

from occbench.bddl import Predicate
from occbench.scene.index import SceneError, SceneIndex

ON_CENTRE_DISTANCE = 0.03
ON_SITE_BELOW = 0.005
ON_SITE_ABOVE = 0.10
IN_SLACK_BELOW = 0.01
UP_HEIGHT = 1.0


class Physics:
    """A view of one instant of the simulation for predicates: positions and contacts.

    Contacts are gathered once per evaluation into a set of owner pairs.
    """

    def __init__(self, index: SceneIndex, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.index, self.model, self.data = index, model, data
        n = data.ncon
        owner = index.geom_owner
        a = owner[data.contact.geom1[:n]] if n else np.empty(0, dtype=int)
        b = owner[data.contact.geom2[:n]] if n else np.empty(0, dtype=int)
        keep = (a >= 0) & (b >= 0) & (a != b)
        self._pairs = {(min(x, y), max(x, y)) for x, y in zip(a[keep], b[keep], strict=True)}

    def touching(self, a: str, b: str) -> bool:
        """True when any geom of instance ``a`` touches any geom of ``b``."""
        x, y = self.index.instance(a).ordinal, self.index.instance(b).ordinal
        return (min(x, y), max(x, y)) in self._pairs

    def position(self, name: str) -> np.ndarray:
        """World position of an instance's root body."""
        return self.data.xpos[self.index.instance(name).root_body]

    def joint(self, qpos_addr: int) -> float:
        """A hinge or slide joint value."""
        return float(self.data.qpos[qpos_addr])


def offset_in_site(data: mujoco.MjData, site_id: int, p: np.ndarray) -> np.ndarray:
    """A world point in a site's frame."""
    centre = data.site_xpos[site_id]
    rot = data.site_xmat[site_id].reshape(3, 3)
    return rot.T @ (np.asarray(p) - centre)


def rests_on_site(d: np.ndarray, size: np.ndarray) -> bool:
    """LIBERO's ``On`` rule for a point ``d`` in a site's frame (site half-sizes ``size``)."""
    return bool(
        size[2] - ON_SITE_BELOW < d[2] < size[2] + ON_SITE_ABOVE
        and abs(d[0]) < size[0]
        and abs(d[1]) < size[1]
    )


def inside_site(d: np.ndarray, size: np.ndarray) -> bool:
    """LIBERO's ``In`` rule for a point ``d`` in a site's frame: in the box, 1 cm slack below."""
    return bool(
        abs(d[0]) < size[0] and abs(d[1]) < size[1] and -size[2] - IN_SLACK_BELOW < d[2] < size[2]
    )


def on(ph: Physics, a: str, b: str) -> bool:
    """``(On a b)``: b is an object, an object's site, or a table region."""
    p = ph.position(a)
    index = ph.index
    if b in index.table_regions:
        ranges = np.asarray(index.table_regions[b].ranges, dtype=float).reshape(-1, 4)
        ox, oy, top = index.workspace_origin
        inside = (
            (ranges[:, 0] < p[0] - ox)
            & (p[0] - ox < ranges[:, 2])
            & (ranges[:, 1] < p[1] - oy)
            & (p[1] - oy < ranges[:, 3])
        )
        dz = p[2] - top
        return (
            bool(inside.any())
            and -ON_SITE_BELOW < dz < ON_SITE_ABOVE
            and ph.touching(a, index.workspace)
        )
    if b in index.sites:
        site = index.sites[b]
        d = offset_in_site(ph.data, site.site_id, p)
        return rests_on_site(d, ph.model.site_size[site.site_id]) and ph.touching(a, site.owner)
    q = ph.position(b)
    return bool(
        q[2] <= p[2]
        and ph.touching(a, b)
        and np.hypot(p[0] - q[0], p[1] - q[1]) < ON_CENTRE_DISTANCE
    )


def inside(ph: Physics, a: str, b: str) -> bool:
    """``(In a site)``: a's position inside the site's box (1 cm slack below)."""
    if b not in ph.index.sites:
        raise SceneError(f"(In {a} {b}): {b!r} is not a site region")
    site = ph.index.sites[b]
    d = offset_in_site(ph.data, site.site_id, ph.position(a))
    return inside_site(d, ph.model.site_size[site.site_id])


def _articulated(kind: str, want_on: bool) -> Callable[[Physics, str], bool]:
    def check(ph: Physics, x: str) -> bool:
        joints = ph.index.joints_of(x, kind)
        if want_on:
            return any(j.articulation.is_on(ph.joint(j.qpos)) for j in joints)
        return all(j.articulation.is_off(ph.joint(j.qpos)) for j in joints)

    return check


def up(ph: Physics, a: str) -> bool:
    """``(Up a)``: a's world height at least 1.0 m."""
    return bool(ph.position(a)[2] >= UP_HEIGHT)


PREDICATES: Mapping[str, Callable[..., bool]] = {
    "On": on,
    "In": inside,
    "Open": _articulated("open", True),
    "Close": _articulated("open", False),
    "TurnOn": _articulated("turn", True),
    "TurnOff": _articulated("turn", False),
    "Up": up,
}


def holds(ph: Physics, predicate: Predicate) -> bool:
    """Whether one atom holds."""
    try:
        fn = PREDICATES[predicate.name]
    except KeyError:
        raise SceneError(
            f"predicate {predicate.name!r} cannot be evaluated; known: {', '.join(PREDICATES)}"
        ) from None
    return fn(ph, *predicate.args)


def evaluate(
    index: SceneIndex, model: mujoco.MjModel, data: mujoco.MjData, goal: tuple[Predicate, ...]
) -> dict[str, bool]:
    """``{"success": all sub-goals hold, "<(P a b)>": bool, ...}`` for the goal's atoms."""
    ph = Physics(index, model, data)
    result = {str(p): holds(ph, p) for p in goal}
    return {"success": all(result.values()), **result}
