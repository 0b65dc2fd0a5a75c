"""The suite tools' errors: checking, calibrating and certifying tasks."""

from __future__ import annotations

from occbench.errors import OccbenchError


class GymnasiumCheckError(OccbenchError, AssertionError):
    """An env that Gymnasium's own ``check_env`` refuses."""


class CalibrationError(OccbenchError, RuntimeError):
    """An expert run that cannot set max steps (it never succeeded)."""


class CertifyError(OccbenchError, ValueError):
    """A task whose sheet or objects the certificate cannot read."""


class CriticalityError(OccbenchError, ValueError):
    """A task the criticality certificate cannot measure."""
