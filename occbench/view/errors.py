"""The 3D viewer's errors."""

from __future__ import annotations

from occbench.errors import OccbenchError


class ViewError(OccbenchError, ValueError):
    """A task or dataset the viewer cannot show; the message says which and why."""
