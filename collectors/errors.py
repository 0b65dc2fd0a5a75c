"""The devices' errors."""

from __future__ import annotations

from occbench.errors import OccbenchError


class DeviceError(OccbenchError, RuntimeError):
    """A device that cannot be opened, or that went away; the message says what to do."""
