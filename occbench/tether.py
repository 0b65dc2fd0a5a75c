"""Worker processes tied to the process that started them: a killed run leaves none behind.

A process started inside ``starting_workers()`` (a spawned worker, a policy's own
process) finds its parent's pid in ``OCCBENCH_PARENT``. ``occbench/__init__`` calls
``tie()`` before anything else it imports, so the worker is tied in the first tens of
milliseconds of its life, not after seconds of imports (MuJoCo, torch, its policy):

- the kernel kills it (SIGKILL) when its parent dies, ``kill -9`` included (Linux's
  ``PR_SET_PDEATHSIG``; elsewhere only the next check holds);
- if its parent died before the tie, it exits at once (``EXIT_ORPHAN``);
- it ignores Ctrl-C (SIGINT): the terminal sends it to the whole process group, and
  the parent, which stops its workers itself, is the one to answer it.

So a run killed at any moment leaves no worker to hold memory or to write into a
folder that ``--resume`` reuses, and the multiprocessing resource tracker, which
waits for every worker to let go of it, ends with them. The variable is removed from
the tied process's environment, so its own children are tied to it, not to the run.
This module imports only the standard library: it runs before everything else.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager

PARENT_ENV = "OCCBENCH_PARENT"
"""Set, while workers start, to the pid they must die with."""
EXIT_ORPHAN = 75
"""Exit status of a worker whose parent died before the worker could tie itself to it."""
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Have the kernel kill this process when its parent dies (Linux; elsewhere nothing)."""
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


def tie() -> None:
    """Tie this process to its parent if it was started in ``starting_workers()``, else nothing."""
    parent = os.environ.pop(PARENT_ENV, "")
    if not parent.isdigit():
        return
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: its signals are not this thread's to set
        pass
    die_with_parent()
    if os.getppid() != int(parent):  # the parent died before the tie: nothing to work for
        os._exit(EXIT_ORPHAN)


def leaves_ctrl_c_to_its_parent() -> bool:
    """Whether this process ignores Ctrl-C (it was tied): a KeyboardInterrupt raised in it
    comes from code (a policy's), not from an operator."""
    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


@contextmanager
def starting_workers() -> Iterator[None]:
    """Processes started (spawned, or ``subprocess`` with this environment) in this block tie
    themselves to this process when they import occbench."""
    before = os.environ.get(PARENT_ENV)
    os.environ[PARENT_ENV] = str(os.getpid())
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(PARENT_ENV, None)
        else:
            os.environ[PARENT_ENV] = before
