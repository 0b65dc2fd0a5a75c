"""occbench's built-in object library: primitive-geom MJCF generated in Python."""

from occbench.objects.builtin.provider import BuiltinProvider

__all__ = ["BuiltinProvider"]
