"""The scene's cameras in a viser scene: frusta where they stand, their images, what they see.

Each camera of the model is a frustum at its pose (MuJoCo cameras look along -z with
+y up; viser's frusta along +z with +y down), with its current image drawn inside and
a label giving the visible fraction of the critical cue (``occbench``'s certificate
measure: its pixels in the full scene / its pixels drawn alone).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

MJ_TO_CV = np.diag([1.0, -1.0, -1.0])  # MuJoCo camera axes -> OpenCV's (x right, y down, z ahead)
FRUSTUM_SCALE = 0.12
COLOURS = {"agentview": (40, 90, 220), "robot0_eye_in_hand": (40, 160, 60)}
RING_COLOUR = (200, 120, 20)


def visibility_api() -> Any:
    """The module holding ``targets_of`` and ``visible_fraction`` (it is being moved)."""
    import importlib

    for name in ("occbench.scene.visibility", "occbench.suite.certify", "occbench.certify"):
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        if hasattr(module, "visible_fraction") and hasattr(module, "targets_of"):
            return module
    raise ImportError("no occbench module provides visible_fraction and targets_of")


def camera_wxyz(xmat: np.ndarray) -> tuple[float, float, float, float]:
    """The viser (OpenCV-convention) orientation of a MuJoCo camera with world rotation ``xmat``."""
    rot = np.asarray(xmat, dtype=np.float64).reshape(3, 3) @ MJ_TO_CV
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(9))
    return (float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3]))


class CameraRig:
    """Frusta of the named cameras of a model, under ``root``.

    Args:
        server: a ``viser.ViserServer``.
        model: the compiled model.
        cameras: MuJoCo camera names to show.
        root: the scene-tree folder.
    """

    def __init__(
        self, server: Any, model: mujoco.MjModel, cameras: Sequence[str], root: str = "/cameras"
    ) -> None:
        self.server = server
        self.model = model
        self.cameras = tuple(cameras)
        self.ids = {}
        for name in self.cameras:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if i < 0:
                raise ValueError(f"the model has no camera named {name!r}")
            self.ids[name] = int(i)
        self.frusta: dict[str, Any] = {}
        self.labels: dict[str, Any] = {}
        self.fractions: dict[str, float] = {}
        with server.atomic():
            for name, i in self.ids.items():
                colour = COLOURS.get(name, RING_COLOUR)
                self.frusta[name] = server.scene.add_camera_frustum(
                    f"{root}/{name}",
                    fov=float(np.radians(model.cam_fovy[i])),
                    aspect=1.0,
                    scale=FRUSTUM_SCALE,
                    color=colour,
                    format="jpeg",
                    jpeg_quality=80,
                )
                shown = "wrist" if name == "robot0_eye_in_hand" else name
                self.labels[name] = server.scene.add_label(
                    f"{root}/{name}/label", shown, position=(0.0, -0.02, 0.0)
                )

    def update_poses(self, data: mujoco.MjData) -> None:
        """Move each frustum to its camera's pose (the wrist camera moves with the arm)."""
        with self.server.atomic():
            for name, i in self.ids.items():
                handle = self.frusta[name]
                handle.position = tuple(float(v) for v in data.cam_xpos[i])
                handle.wxyz = camera_wxyz(data.cam_xmat[i])

    def set_images(self, images: Mapping[str, np.ndarray]) -> None:
        """Draw each camera's image inside its frustum."""
        with self.server.atomic():
            for name, image in images.items():
                if name in self.frusta:
                    self.frusta[name].image = image

    def set_fractions(self, fractions: Mapping[str, float], cue: str) -> None:
        """Write each camera's visible fraction of the cue next to it."""
        self.fractions = dict(fractions)
        with self.server.atomic():
            for name, frac in fractions.items():
                if name in self.labels:
                    shown = "wrist" if name == "robot0_eye_in_hand" else name
                    self.labels[name].text = f"{shown}: {frac:.2f} of {cue}"


def measure(
    renderer: Any, data: mujoco.MjData, cameras: Sequence[str], target: Any, size: int
) -> dict[str, float]:
    """Visible fraction of ``target`` in each camera, at the state in ``data``."""
    vis = visibility_api()
    return {cam: vis.visible_fraction(renderer, data, cam, target, size)[0] for cam in cameras}
