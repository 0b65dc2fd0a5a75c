"""PyBullet, imported quietly: its C code prints to stdout, which is the command's own."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence what PyBullet's C code prints to stdout (its build time on import, the EGL
    plugin's device report), so that a command's own output stays its own."""
    sys.stdout.flush()
    libc = ctypes.CDLL(None)
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def bullet() -> Any:
    """The ``pybullet`` module, imported quietly."""
    if "pybullet" not in sys.modules:
        with quiet_stdout():
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]
