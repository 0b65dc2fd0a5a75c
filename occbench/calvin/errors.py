"""What goes wrong reading a CALVIN split or a ``calvin_env`` checkout."""

from __future__ import annotations

from occbench.errors import OccbenchError


class CalvinError(OccbenchError, ValueError):
    """The split, the checkout or the settings refuse the whole replay (one line, exit 2)."""
