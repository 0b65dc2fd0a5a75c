"""Progress bars that read well where they end up: a bar on a terminal, lines in a log.

``tqdm`` here is tqdm's bar, unchanged, when its stream is a terminal. Anywhere else
(a file, a pipe, a CI log) the carriage-return redraws that would pile up into one
giant line become whole lines, at most one every ``LINE_INTERVAL_S`` seconds plus the
final one, without escape codes. Use it as a drop-in: ``from occbench.progress import tqdm``.
"""

from __future__ import annotations

import os
import sys
from typing import IO, Any

from tqdm import tqdm as _tqdm

LINE_INTERVAL_S = 10.0
"""Seconds between progress lines when the output is not a terminal."""


def is_terminal(stream: Any) -> bool:
    """Whether ``stream`` is an interactive terminal that understands carriage returns."""
    isatty = getattr(stream, "isatty", None)
    try:
        tty = bool(isatty()) if callable(isatty) else False
    except (OSError, ValueError):  # a closed stream
        return False
    return tty and os.environ.get("TERM", "") != "dumb"


class LineWriter:
    """A file for tqdm that turns each redraw into a line of its own (and drops repeats)."""

    def __init__(self, stream: IO[str]) -> None:
        self.stream = stream
        self.encoding = getattr(stream, "encoding", "utf-8")
        self._last = ""

    def write(self, text: str) -> int:
        """Write every non-empty, new redraw in ``text`` as a line."""
        for part in text.replace("\n", "\r").split("\r"):
            line = part.rstrip()
            if line and line != self._last:
                self.stream.write(line + "\n")
                self._last = line
        return len(text)

    def flush(self) -> None:
        """Flush the stream."""
        self.stream.flush()

    def isatty(self) -> bool:
        """Never a terminal."""
        return False


class tqdm(_tqdm):  # noqa: N801  (a drop-in for tqdm's own name)
    """tqdm's bar on a terminal; plain lines (every ``LINE_INTERVAL_S``) everywhere else."""

    def __init__(self, *args: Any, file: IO[str] | None = None, **kwargs: Any) -> None:
        stream = file if file is not None else sys.stderr
        self._lines = not kwargs.get("disable") and not is_terminal(stream)
        if self._lines:
            stream = LineWriter(stream)  # type: ignore[assignment]
            kwargs.setdefault("mininterval", LINE_INTERVAL_S)
            kwargs.setdefault("ascii", True)
            kwargs.setdefault("ncols", 100)
            kwargs["dynamic_ncols"] = False
        super().__init__(*args, file=stream, **kwargs)

    def close(self) -> None:
        """End the bar; in a log, a bar with ``leave=False`` still writes how it ended."""
        if getattr(self, "_lines", False) and not self.leave and not self.disable:
            self.refresh()
        super().close()
