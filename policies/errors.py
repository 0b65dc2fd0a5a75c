"""Errors of finding and building policies."""

from __future__ import annotations

from occbench.errors import OccbenchError


class PolicyError(OccbenchError, ValueError):
    """A policy that cannot be found, or options it does not take."""
