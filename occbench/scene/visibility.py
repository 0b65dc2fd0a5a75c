"""How much of an object a camera sees: the measure behind the certificate, replay and the viewer.

Visible fraction of a target in a camera = its pixels in a segmentation render of
the full scene / the pixels of its whole projection when only the target is drawn,
from the same camera at the same state. The whole projection counts what falls
outside the frame too: when the target drawn alone touches the frame's edge, it is
drawn again by the same camera with a field of view ``WIDE`` times as wide (in
tangent) on an image ``WIDE`` times as large, whose centre is the camera's own image
pixel for pixel. A sliver at the frame's edge is therefore a small fraction, not 1.
Self-occlusion is not occlusion; a target outside the view has fraction 0. A target
is an instance, a named part of one (``knob`` of the stove: bodies, geoms or the
geoms that draw a named mesh), or the body that holds a region's site.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from occbench.scene.errors import VisibilityError
from occbench.scene.index import SceneIndex, subtree_bodies
from occbench.scene.render import MAX_IMAGE_SIZE

ALONE_GROUP = 5  # geom group a target is moved to while it is rendered alone
WIDE = 3  # the whole projection is counted on a camera this many times as wide (in tangent)
MAX_WIDE_FOVY = 175.0  # degrees: wider cameras are clipped here (only the wrist gets near)


@dataclass(frozen=True)
class Target:
    """Something whose visibility is measured: an instance or a named part of one."""

    name: str
    geoms: np.ndarray


def _geoms_of_bodies(model: mujoco.MjModel, bodies: Sequence[int]) -> np.ndarray:
    return np.flatnonzero(np.isin(model.geom_bodyid, list(bodies)))


def resolve_target(
    model: mujoco.MjModel, index: SceneIndex, name: str, part: str | None = None
) -> Target:
    """An instance, ``instance.part``, or a site key (the body that holds the site)."""
    if name in index.sites:
        site = index.sites[name]
        body = int(model.site_bodyid[site.site_id])
        owner = index.instance(site.owner)
        if body == owner.root_body:
            return Target(owner.name, _geoms_of_bodies(model, owner.bodies))
        label = f"{owner.name}.{model.body(body).name.removeprefix(owner.name + '_')}"
        return Target(label, _geoms_of_bodies(model, subtree_bodies(model, body)))
    inst = index.instance(name)
    if part is None:
        return Target(inst.name, _geoms_of_bodies(model, inst.bodies))
    parts = inst.info.parts if inst.info else {}
    if part not in parts:
        raise VisibilityError(
            f"{inst.name} ({inst.category}) has no part {part!r}; parts: {sorted(parts)}"
        )
    geoms: list[int] = []
    for name in parts[part]:
        full = f"{inst.name}_{name}"
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, full)
        mesh = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MESH, full)
        if body >= 0:
            geoms.extend(_geoms_of_bodies(model, subtree_bodies(model, body)))
        elif mesh >= 0:  # every geom that draws the mesh (LIBERO's drawer handles)
            drawn = (model.geom_type == mujoco.mjtGeom.mjGEOM_MESH) & (model.geom_dataid == mesh)
            geoms.extend(np.flatnonzero(drawn).tolist() or [-1])
        else:
            geoms.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, full))
    if min(geoms, default=-1) < 0:
        raise VisibilityError(f"part {part!r} of {inst.name} names a body or geom the model lacks")
    return Target(f"{inst.name}.{part}", np.array(sorted(set(geoms))))


def targets_of(env: Any) -> tuple[Target, list[Target]]:
    """The critical target and every target of interest (the critical one included)."""
    model, index = env.model, env.scene.index
    cue = env.problem.critical_cue
    if cue is None:
        raise VisibilityError(
            f"{env.problem.path or env.problem.name}: the sheet has no "
            "'Critical cue: <instance>' line"
        )
    critical = resolve_target(model, index, cue.instance, cue.part)
    others = [resolve_target(model, index, n) for n in env.problem.obj_of_interest]
    names = {t.name for t in others}
    return critical, ([critical] if critical.name not in names else []) + others


def visible_fraction(
    renderer: Any, data: mujoco.MjData, camera: str, target: Target, size: int
) -> tuple[float, np.ndarray]:
    """Fraction of ``target``'s whole projection visible from ``camera``, and its visible mask."""
    model = renderer.model
    seg = renderer.segment(data, camera, size)
    mask = np.isin(seg, target.geoms)
    groups = model.geom_group[target.geoms].copy()
    model.geom_group[target.geoms] = ALONE_GROUP
    try:
        alone = np.isin(renderer.segment(data, camera, size, only_group=ALONE_GROUP), target.geoms)
        total = int(alone.sum())
        if total and _touches_edge(alone):
            total = max(total, _whole_projection(renderer, data, camera, target, size))
    finally:
        model.geom_group[target.geoms] = groups
    return (float(mask.sum()) / total if total else 0.0), mask


def _touches_edge(mask: np.ndarray) -> bool:
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def _whole_projection(
    renderer: Any, data: mujoco.MjData, camera: str, target: Target, size: int
) -> int:
    """Pixels of the target drawn alone by ``camera`` widened ``WIDE`` times (same pixel size)."""
    model = renderer.model
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam < 0:
        raise VisibilityError(f"no camera named {camera!r}")
    fovy = float(model.cam_fovy[cam])
    tan = np.tan(np.radians(fovy) / 2.0)
    grow = min(float(WIDE), MAX_IMAGE_SIZE / size, np.tan(np.radians(MAX_WIDE_FOVY) / 2.0) / tan)
    wide = float(np.degrees(2.0 * np.arctan(grow * tan)))
    side = int(round(size * grow))  # the side grows with the tangent: pixels keep their size
    model.cam_fovy[cam] = wide
    try:
        seg = renderer.segment(data, camera, side, only_group=ALONE_GROUP)
    finally:
        model.cam_fovy[cam] = fovy
    return int(np.isin(seg, target.geoms).sum())
