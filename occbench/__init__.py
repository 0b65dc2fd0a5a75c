"""occbench: occlusion-focused manipulation benchmark on LIBERO's BDDL dialect and robosuite 1.5."""

from occbench import _gl

_gl.configure()

__version__ = "0.1.0"
