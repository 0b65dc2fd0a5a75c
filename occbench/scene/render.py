"""Offscreen rendering of named cameras straight through ``mujoco.Renderer``.

One renderer per image size, shared by every camera of that size; images come
back upright (MuJoCo's Python renderer flips OpenGL's rows). The scene option
shows the scene's visual geoms (group 1) and the robot, either as its collision
meshes (group 0, the default: about five times cheaper on a CPU) or as its detailed
visual meshes (group 3, ``robot_look="mesh"``); it hides robosuite's mocap targets
(group 2) and all sites.
"""

from __future__ import annotations

import atexit
import weakref
from collections.abc import Iterable

import mujoco
import numpy as np

from occbench.scene.errors import RenderError

ROBOT_LOOKS = {"simple": 0, "mesh": 3}


def scene_option(robot_look: str = "simple") -> mujoco.MjvOption:
    """Visual groups shown in occbench images: the scene, the robot in the chosen look, no sites."""
    if robot_look not in ROBOT_LOOKS:
        raise RenderError(f"robot_look must be one of {sorted(ROBOT_LOOKS)}, got {robot_look!r}")
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[1] = 1
    opt.geomgroup[ROBOT_LOOKS[robot_look]] = 1
    opt.sitegroup[:] = 0
    return opt


def check_gl_backend() -> None:
    """Fail with what to do when mujoco picked another GL backend than occbench's.

    MuJoCo fixes its backend when it is first imported; a script that imports
    mujoco before occbench, with ``MUJOCO_GL`` unset, gets GLFW, which needs a display.
    """
    from mujoco.rendering.classic import gl_context

    from occbench import _gl

    chosen = getattr(gl_context, "_MUJOCO_GL", _gl.backend()) or "glfw"
    if chosen != _gl.backend() and chosen in ("glfw", "enable", "on", "true", "1"):
        raise RenderError(
            f"mujoco was imported with the {chosen!r} GL backend before occbench set "
            f"MUJOCO_GL={_gl.backend()}: import occbench before mujoco, or export "
            f"MUJOCO_GL={_gl.backend()}"
        )


MAX_IMAGE_SIZE = 2048
"""The largest image side occbench renders (an offscreen buffer of 2048x2048)."""


class CameraRenderer:
    """Renders cameras of one model at fixed sizes; close it before the model goes."""

    def __init__(self, model: mujoco.MjModel, robot_look: str = "simple") -> None:
        check_gl_backend()
        self.model = model
        self.option = scene_option(robot_look)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._seg: dict[tuple[int, int], mujoco.Renderer] = {}

    def _get(self, cache: dict, height: int, width: int, segmentation: bool) -> mujoco.Renderer:
        key = (height, width)
        if not (0 < height <= MAX_IMAGE_SIZE and 0 < width <= MAX_IMAGE_SIZE):
            raise RenderError(
                f"image size {height}x{width}: sizes go from 1 to {MAX_IMAGE_SIZE} pixels"
            )
        if key not in cache:
            # the offscreen buffer is sized by the model: grow it to the largest camera asked for
            g = self.model.vis.global_
            g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
            r = mujoco.Renderer(self.model, height=height, width=width)
            if segmentation:
                r.enable_segmentation_rendering()
            cache[key] = r
            # mujoco's EGL module terminates the display at exit; free this context before it
            # does (atexit runs last-registered first), without keeping the renderer alive
            ref = weakref.ref(r)
            atexit.register(lambda: (x := ref()) is not None and x.close())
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
        self,
        data: mujoco.MjData,
        camera: str,
        height: int,
        width: int | None = None,
        only_group: int | None = None,
    ) -> np.ndarray:
        """Per-pixel geom id (H, W) int32, -1 where no geom is seen.

        ``only_group``: draw nothing but the geoms of that group.
        """
        r = self._get(self._seg, height, width or height, True)
        option = self.option
        if only_group is not None:
            option = mujoco.MjvOption()
            option.geomgroup[:] = 0
            option.geomgroup[only_group] = 1
            option.sitegroup[:] = 0
        r.update_scene(data, camera=camera, scene_option=option)
        seg = r.render()
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def close(self) -> None:
        """Free the GL contexts."""
        for cache in (self._renderers, self._seg):
            for r in cache.values():
                r.close()
            cache.clear()
