"""Progress bars that read well where they end up: a bar on a terminal, lines in a log.

``tqdm`` here is tqdm's bar, unchanged, when its stream is a terminal. Anywhere else
(a file, a pipe, a CI log) the carriage-return redraws that would pile up into one
giant line become whole lines without escape codes: the first, one each time the count
has grown by another ``LINE_PERCENT`` % of the total, and the final one (a bar of no
known total: at most one every ``LINE_INTERVAL_S`` seconds). Use it as a drop-in:
``from occbench.progress import tqdm``.
"""

from __future__ import annotations

import math
import os
import sys
from typing import IO, Any

from tqdm import tqdm as _tqdm

LINE_PERCENT = 5
"""Percent of the total between progress lines when the output is not a terminal."""
LINE_INTERVAL_S = 10.0
"""Seconds between progress lines of a bar with no known total, when not on a terminal."""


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


def line_step(total: float | None) -> int | None:
    """Items between two progress lines of a bar of ``total`` (None: no known total)."""
    if total is None or not math.isfinite(total) or total <= 0:
        return None
    return max(1, math.ceil(total * LINE_PERCENT / 100))


class tqdm(_tqdm):  # noqa: N801  (a drop-in for tqdm's own name)
    """tqdm's bar on a terminal; plain lines (every ``LINE_PERCENT`` %) everywhere else."""

    def __init__(self, *args: Any, file: IO[str] | None = None, **kwargs: Any) -> None:
        stream = file if file is not None else sys.stderr
        self._lines = not kwargs.get("disable") and not is_terminal(stream)
        if self._lines:
            stream = LineWriter(stream)  # type: ignore[assignment]
            total = kwargs.get("total")
            if total is None and args and hasattr(args[0], "__len__"):
                total = len(args[0])
            step = line_step(total)
            if step is None:
                kwargs.setdefault("mininterval", LINE_INTERVAL_S)
            else:  # a line per step of the count, however long or short it took
                kwargs.setdefault("miniters", step)
                kwargs.setdefault("mininterval", 0)
                kwargs.setdefault("maxinterval", math.inf)  # tqdm's monitor: no miniters=1
            kwargs.setdefault("ascii", True)
            kwargs.setdefault("ncols", 100)
            kwargs["dynamic_ncols"] = False
        super().__init__(*args, file=stream, **kwargs)

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        """Draw the bar; in a log, not again for a count and postfix already written."""
        if getattr(self, "_lines", False) and msg is None:
            key = (self.n, self.postfix)
            if key == getattr(self, "_shown", None):
                return True
            self._shown = key
        return super().display(msg, pos)

    def set_postfix(self, ordered_dict: Any = None, refresh: bool = True, **kwargs: Any) -> None:
        """tqdm's; in a log the new postfix waits for the next line (no line of its own)."""
        lines = getattr(self, "_lines", False)
        super().set_postfix(ordered_dict, refresh=refresh and not lines, **kwargs)

    def close(self) -> None:
        """End the bar; in a log, a bar with ``leave=False`` still writes how it ended."""
        if getattr(self, "_lines", False) and not self.leave and not self.disable:
            self.refresh()
        super().close()
