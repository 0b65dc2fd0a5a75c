"""Offscreen rendering of named cameras straight through ``mujoco.Renderer``.

One renderer per image size, shared by every camera of that size; images come
back upright (MuJoCo's Python renderer flips OpenGL's rows). The scene option
hides what no camera should show: the robot's collision meshes (geom group 0),
robosuite's mocap targets (group 2) and all sites.
"""

from __future__ import annotations

from collections.abc import Iterable

import mujoco
import numpy as np


def scene_option() -> mujoco.MjvOption:
    """Visual groups shown in every occbench image: visual geoms (group 1) only, no sites."""
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[1] = 1
    opt.sitegroup[:] = 0
    return opt


class CameraRenderer:
    """Renders cameras of one model at fixed sizes; close it before the model goes."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.option = scene_option()
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._seg: dict[tuple[int, int], mujoco.Renderer] = {}

    def _get(self, cache: dict, height: int, width: int, segmentation: bool) -> mujoco.Renderer:
        key = (height, width)
        if key not in cache:
            r = mujoco.Renderer(self.model, height=height, width=width)
            if segmentation:
                r.enable_segmentation_rendering()
            cache[key] = r
        return cache[key]

    def render(
        self, data: mujoco.MjData, cameras: Iterable[str], height: int, width: int | None = None
    ) -> dict[str, np.ndarray]:
        """RGB uint8 images (H, W, 3), upright, one per camera name."""
        r = self._get(self._renderers, height, width or height, False)
        out = {}
        for cam in cameras:
            r.update_scene(data, camera=cam, scene_option=self.option)
            out[cam] = r.render()
        return out

    def segment(
        self, data: mujoco.MjData, camera: str, height: int, width: int | None = None
    ) -> np.ndarray:
        """Per-pixel geom id (H, W) int32, -1 where no geom is seen."""
        r = self._get(self._seg, height, width or height, True)
        r.update_scene(data, camera=camera, scene_option=self.option)
        seg = r.render()
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def close(self) -> None:
        """Free the GL contexts."""
        for r in (*self._renderers.values(), *self._seg.values()):
            r.close()
        self._renderers.clear()
        self._seg.clear()
