"""The occlusion certificate: how much of each object of interest every camera sees.

Fractions are ``occbench.scene.visibility.visible_fraction``. A task passes when
its critical object (the sheet's ``Critical cue:``, read by ``occbench.bddl``) is at
most ``AGENT_MAX`` visible in the agent view and at least ``RING_MIN`` visible in
some ring camera (means over the task's init states).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from occbench.env import CAMERA_ALIASES
from occbench.errors import OccbenchError
from occbench.scene.ring import ring
from occbench.scene.visibility import targets_of, visible_fraction

AGENT_MAX = 0.35
RING_MIN = 0.70
DEPLOYED = ("agentview", "wrist")


class CertifyError(OccbenchError, ValueError):
    """A task whose sheet or objects the certificate cannot read."""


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
                        renderer, env.data, CAMERA_ALIASES.get(cam, cam), t, size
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
        name = CAMERA_ALIASES.get(cam, cam)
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
