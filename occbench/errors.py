"""The root of every error occbench reports to a user as one line, and the top level's errors.

Each package's errors live in its own ``errors.py`` (``occbench.scene.errors``,
``occbench.eval.errors``...), one name per class across occbench; the modules that raise
them import them from there. They subclass ``OccbenchError`` and keep a builtin base that
says what kind of failure it is (``class RunError(OccbenchError, ValueError)``), so code
that catches ``ValueError`` still does. ``occbench.cli.main`` catches the root once,
prints the message and exits with ``EXIT_BAD_INPUT``.
"""

from __future__ import annotations

EXIT_BAD_INPUT = 2
"""Exit status of a command refused for bad input (one line on stderr, nothing written)."""


class OccbenchError(Exception):
    """Root of every error occbench reports as one line (exit 2)."""


class TaskNotFoundError(OccbenchError, LookupError):
    """A task id that no suite has, and that is not a file either."""


class OptionError(OccbenchError, ValueError):
    """A command-line value that does not fit its option."""


class InitStateError(OccbenchError, ValueError):
    """Init states that cannot be used: missing, malformed, or made for another model."""


class BestViewError(OccbenchError, LookupError):
    """A task whose suite records no best fixed view."""


class TaskBuildError(OccbenchError, RuntimeError):
    """A task file whose scene cannot be built (message: ``FILE[:LINE:COL]: reason``)."""
