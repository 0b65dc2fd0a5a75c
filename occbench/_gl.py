"""Pick the headless OpenGL backend before MuJoCo is imported.

EGL (Mesa llvmpipe) is the default: it is as fast as OSMesa here (bench/env_speed.py
measures both) and ships with more images. A user's own ``MUJOCO_GL`` wins.
"""

from __future__ import annotations

import os

DEFAULT_BACKEND = "egl"


def configure() -> str:
    """Set ``MUJOCO_GL`` (and PyOpenGL's platform to match) unless the user set it."""
    backend = os.environ.setdefault("MUJOCO_GL", DEFAULT_BACKEND)
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def backend() -> str:
    """The GL backend in use."""
    return os.environ.get("MUJOCO_GL", DEFAULT_BACKEND)
