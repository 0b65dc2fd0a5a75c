"""The object library's errors."""

from __future__ import annotations

from occbench.errors import OccbenchError


class ObjectLibraryError(OccbenchError, ValueError):
    """A category or instance the library cannot provide."""
