"""The exceptions of occbench collect; each message says what was wrong and what to do."""

from __future__ import annotations

from occbench.errors import OccbenchError


class CollectError(OccbenchError, RuntimeError):
    """A collection session that cannot start or go on."""


class DeviceNotFound(CollectError):
    """A device name that no installed package provides, or options it does not take."""
