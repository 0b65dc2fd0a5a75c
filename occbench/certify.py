"""The occlusion certificate: how much of each object of interest every camera sees.

Visible fraction of an object in a camera = its pixels in a segmentation render of
the full scene / its pixels when only the object is drawn, from the same camera at
the same state. Self-occlusion is therefore not occlusion; an object outside the
view has fraction 0. A task passes when its critical object is at most
``AGENT_MAX`` visible in the agent view and at least ``RING_MIN`` visible in some
ring camera (means over the task's init states).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import mujoco
import numpy as np

from occbench.scene.index import SceneIndex, subtree_bodies
from occbench.scene.ring import ring

AGENT_MAX = 0.35
RING_MIN = 0.70
ALONE_GROUP = 5  # geom group a target is moved to while it is rendered alone
CUE = re.compile(r"critical cue:\s*(?:part\s+(?P<part>\w+)\s+of\s+)?(?P<instance>\w+)", re.I)
DEPLOYED = ("agentview", "wrist")
CAMERA_NAMES = {"wrist": "robot0_eye_in_hand"}


class CertifyError(ValueError):
    """A task whose sheet or objects the certificate cannot read."""


@dataclass(frozen=True)
class Target:
    """Something whose visibility is measured: an instance or a named part of one."""

    name: str
    geoms: np.ndarray


@dataclass
class TaskCertificate:
    """Per camera and object: visible fraction over init states."""

    task_id: str
    critical: str
    fractions: dict[str, dict[str, list[float]]] = field(default_factory=dict)

    def stat(self, camera: str, obj: str) -> dict[str, float]:
        """Mean and minimum visible fraction of ``obj`` in ``camera``."""
        v = np.asarray(self.fractions[camera][obj])
        return {"mean": float(v.mean()), "min": float(v.min())}

    @property
    def ring_cameras(self) -> list[str]:
        """The cameras other than the deployed ones."""
        return [c for c in self.fractions if c not in DEPLOYED]

    @property
    def best_ring(self) -> tuple[str, float]:
        """The ring camera that sees the critical object best, and its mean fraction."""
        means = {c: self.stat(c, self.critical)["mean"] for c in self.ring_cameras}
        cam = max(means, key=lambda c: means[c])
        return cam, means[cam]

    @property
    def passed(self) -> bool:
        """Hidden from the agent view, seen by some ring camera."""
        agent = self.stat("agentview", self.critical)["mean"]
        return agent <= AGENT_MAX and self.best_ring[1] >= RING_MIN

    def as_json(self) -> dict:
        """The certificate in the documented JSON layout."""
        return {
            "critical_object": self.critical,
            "passed": self.passed,
            "cameras": {
                cam: {obj: self.stat(cam, obj) for obj in objs}
                for cam, objs in self.fractions.items()
            },
        }


def critical_cue(sheet: str) -> tuple[str, str | None]:
    """``(instance, part)`` named by the sheet's ``Critical cue:`` line."""
    m = CUE.search(sheet)
    if not m:
        raise CertifyError("the task's sheet has no 'Critical cue: <instance>' line")
    return m.group("instance").lower(), (m.group("part") or None)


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
        raise CertifyError(
            f"{inst.name} ({inst.category}) has no part {part!r}; parts: {sorted(parts)}"
        )
    geoms: list[int] = []
    for name in parts[part]:
        full = f"{inst.name}_{name}"
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, full)
        if body >= 0:
            geoms.extend(_geoms_of_bodies(model, subtree_bodies(model, body)))
        else:
            geoms.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, full))
    if min(geoms, default=-1) < 0:
        raise CertifyError(f"part {part!r} of {inst.name} names a body or geom the model lacks")
    return Target(f"{inst.name}.{part}", np.array(sorted(set(geoms))))


def targets_of(env) -> tuple[Target, list[Target]]:  # type: ignore[no-untyped-def]
    """The critical target and every target of interest (the critical one included)."""
    model, index = env.model, env.scene.index
    instance, part = critical_cue(env.problem.sheet)
    critical = resolve_target(model, index, instance, part)
    others = [resolve_target(model, index, n) for n in env.problem.obj_of_interest]
    names = {t.name for t in others}
    return critical, ([critical] if critical.name not in names else []) + others


def visible_fraction(
    renderer, data, camera: str, target: Target, size: int
) -> tuple[float, np.ndarray]:  # type: ignore[no-untyped-def]
    """Fraction of ``target`` visible from ``camera``, and its visible mask in the full scene."""
    model = renderer.model
    seg = renderer.segment(data, camera, size)
    mask = np.isin(seg, target.geoms)
    groups = model.geom_group[target.geoms].copy()
    model.geom_group[target.geoms] = ALONE_GROUP
    try:
        alone = renderer.segment(data, camera, size, only_group=ALONE_GROUP)
    finally:
        model.geom_group[target.geoms] = groups
    total = int(np.isin(alone, target.geoms).sum())
    return (float(mask.sum()) / total if total else 0.0), mask


def certify_task(
    task_id: str, *, size: int = 128, states: int | None = None, png_dir: str | Path | None = None
) -> TaskCertificate:
    """Measure one task over its init states (or the first ``states`` of them)."""
    from occbench.env import OccEnv
    from occbench.scene.render import CameraRenderer

    env = OccEnv(task_id, cameras=(), extra_cameras=ring("libero"))
    renderer = CameraRenderer(env.model)
    try:
        init = env.load_init_states()
        if states is not None:
            init = init[:states]
        critical, targets = targets_of(env)
        cams = ["agentview", "wrist", *(s.name for s in env.scene.camera_specs[1:])]
        cert = TaskCertificate(task_id, critical.name)
        cert.fractions = {c: {t.name: [] for t in targets} for c in cams}
        for i, state in enumerate(init):
            env.set_state(state)
            for cam in cams:
                for t in targets:
                    frac, _ = visible_fraction(
                        renderer, env.data, CAMERA_NAMES.get(cam, cam), t, size
                    )
                    cert.fractions[cam][t.name].append(frac)
            if i == 0 and png_dir is not None:
                _contact_sheet(env, renderer, cams, critical, cert, Path(png_dir), max(size, 192))
        return cert
    finally:
        renderer.close()
        env.close()


def _contact_sheet(env, renderer, cams, critical, cert, out: Path, size: int) -> Path:  # type: ignore[no-untyped-def]
    from occbench.viz import contact_sheet

    tiles = []
    for cam in cams:
        name = CAMERA_NAMES.get(cam, cam)
        img = renderer.render(env.data, [name], size)[name].copy()
        frac, mask = visible_fraction(renderer, env.data, name, critical, size)
        contours, _ = cv2.findContours(
            mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
        )
        cv2.drawContours(img, contours, -1, (255, 0, 255), 2)
        tiles.append((f"{cam}: {frac:.2f} visible", img))
    verdict = "PASS" if cert.passed else "FAIL"
    label = f"{cert.task_id}: {critical.name} (outlined), init state 0 - {verdict}"
    return contact_sheet([(label, tiles)], out / f"{cert.task_id}.png")


def certify(task_ids: Sequence[str], **kwargs) -> dict[str, TaskCertificate]:  # type: ignore[no-untyped-def]
    """Certificates of several tasks."""
    return {t: certify_task(t, **kwargs) for t in task_ids}


def format_table(certs: dict[str, TaskCertificate]) -> str:
    """A plain-text table: the critical object's mean (min) fraction per camera, and the verdict."""
    cams = list(next(iter(certs.values())).fractions) if certs else []
    head = (
        f"{'task':14s} {'critical object':36s} " + " ".join(f"{c:>11s}" for c in cams) + "  verdict"
    )
    lines = [head, "-" * len(head)]
    for task_id, cert in certs.items():
        cells = []
        for c in cams:
            s = cert.stat(c, cert.critical)
            cells.append(f"{s['mean']:.2f}({s['min']:.2f})".rjust(11))
        verdict = "pass" if cert.passed else "FAIL"
        lines.append(f"{task_id:14s} {cert.critical:36s} " + " ".join(cells) + f"  {verdict}")
    return "\n".join(lines)
