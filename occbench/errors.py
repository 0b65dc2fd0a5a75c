"""The root of every error occbench reports to a user as one line.

Each package's errors subclass ``OccbenchError`` and keep a builtin base that says
what kind of failure it is (``class RunError(OccbenchError, ValueError)``), so code
that catches ``ValueError`` still does. ``occbench.cli.main`` catches the root once,
prints the message and exits with ``EXIT_BAD_INPUT``.
"""

from __future__ import annotations

EXIT_BAD_INPUT = 2
"""Exit status of a command refused for bad input (one line on stderr, nothing written)."""


class OccbenchError(Exception):
    """Root of every error occbench reports as one line (exit 2)."""
