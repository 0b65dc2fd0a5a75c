"""One episode re-rendered from its states: every camera, checked against the record.

For each frame: restore the stored float64 state (``OccEnv.set_state``: forward
kinematics, the controller's state, visual-only state such as a stove's burner),
render every camera, compare the sha256 of each recorded camera's image with the
one taken when the frame was first rendered (the mp4 is lossy, the hashes are not),
compare ``evaluate()["success"]`` with the recorded flag and, on request, measure
the visible fraction of the task's critical object from each camera. No physics
is stepped, so nothing can drift.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from occbench.dataset.sidecar import image_sha256
from occbench.env import CAMERA_ALIASES, OccEnv
from occbench.scene.visibility import Target, visible_fraction


@dataclass(frozen=True)
class RenderPlan:
    """What to render for every frame.

    Attributes:
        sizes: camera name -> image size (height and width), in output order.
        visibility: cameras whose critical-object visible fraction is measured.
    """

    sizes: dict[str, int]
    visibility: tuple[str, ...] = ()


@dataclass
class RenderedEpisode:
    """An episode as re-rendered.

    Attributes:
        images: camera -> (T, H, W, 3) uint8.
        visibility: camera -> (T,) float32 visible fraction of the critical object.
        frame_sha256: camera -> the sha256 of each frame's image.
        image_mismatches: (frame, camera) whose image differs from the recorded hash.
        success_mismatches: frames whose success differs from the recorded flag.
        recorded_success: the episode's success as recorded.
        replayed_success: the success at the restored state after the last action.
    """

    images: dict[str, np.ndarray]
    visibility: dict[str, np.ndarray] = field(default_factory=dict)
    frame_sha256: dict[str, list[str]] = field(default_factory=dict)
    image_mismatches: list[tuple[int, str]] = field(default_factory=list)
    success_mismatches: list[int] = field(default_factory=list)
    recorded_success: bool = False
    replayed_success: bool = False

    @property
    def frames(self) -> int:
        """Frames rendered."""
        return len(next(iter(self.images.values()))) if self.images else 0

    @property
    def ok(self) -> bool:
        """Every recorded image, every flag and the episode's success reproduced."""
        return not self.first_mismatch()

    def first_mismatch(self) -> str:
        """The first difference, in words ('' when there is none)."""
        if self.image_mismatches:
            t, cam = self.image_mismatches[0]
            return (
                f"frame {t}: the {cam} image differs from the recorded one "
                f"({len(self.image_mismatches)} images differ)"
            )
        if self.success_mismatches:
            return (
                f"frame {self.success_mismatches[0]}: evaluate() gives another success than "
                f"recorded ({len(self.success_mismatches)} frames differ)"
            )
        if self.recorded_success != self.replayed_success:
            return (
                f"the final state's success is {self.replayed_success}, "
                f"recorded {self.recorded_success}"
            )
        return ""


def render_episode(
    env: OccEnv,
    states: np.ndarray,
    record: dict[str, Any],
    plan: RenderPlan,
    target: Target | None = None,
) -> RenderedEpisode:
    """Re-render one episode's ``states`` as ``plan`` says and check them against ``record``."""
    if plan.visibility and target is None:
        raise ValueError("visibility needs the task's critical target")
    n = len(states)
    by_size: dict[int, list[str]] = {}
    for cam, size in plan.sizes.items():
        by_size.setdefault(size, []).append(cam)
    images = {c: np.empty((n, s, s, 3), dtype=np.uint8) for c, s in plan.sizes.items()}
    seen = {c: np.empty(n, dtype=np.float32) for c in plan.visibility}
    recorded = record.get("frame_sha256", {})
    flags = record.get("frame_success", "")
    out = RenderedEpisode(images, seen, {c: [] for c in plan.sizes})
    for t, state in enumerate(states):
        env.set_state(state)
        for size, cams in by_size.items():
            for cam, image in env.render_cameras(cams, size).items():
                images[cam][t] = image
                digest = image_sha256(image)
                out.frame_sha256[cam].append(digest)
                if cam in recorded and recorded[cam][t] != digest:
                    out.image_mismatches.append((t, cam))
        for cam in plan.visibility:
            name = CAMERA_ALIASES.get(cam, cam)
            seen[cam][t] = visible_fraction(env.renderer, env.data, name, target, plan.sizes[cam])[
                0
            ]
        if t < len(flags) and bool(env.evaluate()["success"]) != (flags[t] == "1"):
            out.success_mismatches.append(t)
    out.recorded_success = bool(record.get("success", False))
    if "final_state" in record:
        env.set_state(np.asarray(record["final_state"], dtype=np.float64))
        out.replayed_success = bool(env.evaluate()["success"])
    return out
