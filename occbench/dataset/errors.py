"""The exceptions of occbench's dataset format; each message says what was wrong and what to do."""

from __future__ import annotations

from occbench.errors import OccbenchError


class DatasetError(OccbenchError, RuntimeError):
    """A dataset folder that occbench cannot use."""


class DatasetRefused(DatasetError):
    """A dataset folder that cannot be created, resumed or read as an occbench dataset."""


class ConventionsError(OccbenchError, LookupError):
    """An unknown convention, or keys that no convention can feed."""
