"""The scripted expert's errors."""

from __future__ import annotations

from occbench.errors import OccbenchError


class NoPlanError(OccbenchError, LookupError):
    """A task the scripted expert has no plan for."""
