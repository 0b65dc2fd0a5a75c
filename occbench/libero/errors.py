"""Errors of LIBERO's data, assets, looks, init files and exports."""

from __future__ import annotations

from occbench.errors import OccbenchError


class StateMapError(OccbenchError, ValueError):
    """LIBERO's states do not fit occbench's model of the task."""


class ExportError(OccbenchError, ValueError):
    """A dataset that cannot be exported as asked."""


class LiberoAssetsError(OccbenchError, FileNotFoundError):
    """LIBERO's assets are not on this machine (or the folder named is not one)."""


class LookError(OccbenchError, ValueError):
    """A look that cannot be read, or a mesh that cannot be decimated."""


class LiberoDataError(OccbenchError, FileNotFoundError):
    """LIBERO's task files are not on this machine (or the folder named is not one)."""


class InitFileError(OccbenchError, ValueError):
    """A ``.pruned_init`` file that is not a pickled numpy array (or not readable)."""
