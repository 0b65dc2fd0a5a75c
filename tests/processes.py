"""A process's family as /proc shows it, for the tests that kill runs (no psutil needed)."""

import os
import signal
import subprocess
import time
from pathlib import Path


def children(pid: int) -> set[int]:
    """Every descendant of ``pid`` now."""
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in out:
                    out.add(k)
                    todo.append(k)
    return out


def alive(pid: int) -> bool:
    """``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "State:\tZ" not in status


def cmdline(pid: int) -> str:
    """``pid``'s command line, words joined by spaces ("" once it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def spawned(pid: int) -> set[int]:
    """The descendants of ``pid`` that multiprocessing spawned (its workers)."""
    return {c for c in children(pid) if "--multiprocessing-fork" in cmdline(c)}


def wait_until(check, limit: float, what: str, proc=None) -> None:
    """Poll ``check()`` until it holds; fail naming ``what`` after ``limit`` s or if ``proc``
    (a ``Popen``) ended first."""
    t0 = time.monotonic()
    while not check():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the run ended before {what} (exit {proc.returncode})")
        assert time.monotonic() - t0 < limit, f"no {what} in {limit:g} s"
        time.sleep(0.01)


def still_alive(pids: set[int], within: float) -> list[int]:
    """The ``pids`` still running ``within`` seconds from now (returns as soon as none is)."""
    deadline = time.monotonic() + within
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return sorted(p for p in pids if alive(p))


def start(cmd: list[str], logs: Path, **kwargs) -> subprocess.Popen:
    """``cmd`` in its own process group, its output to ``logs``.out and .err: files, not
    pipes, which a worker that outlived its run would hold open."""
    with open(f"{logs}.out", "w") as out, open(f"{logs}.err", "w") as err:
        return subprocess.Popen(cmd, stdout=out, stderr=err, text=True, start_new_session=True,
                                **kwargs)  # fmt: skip


def output(logs: Path) -> tuple[str, str]:
    """What a command started by ``start`` wrote: stdout, stderr."""
    return Path(f"{logs}.out").read_text(), Path(f"{logs}.err").read_text()


def assert_all_end(pids: set[int], within: float) -> None:
    """Every one of ``pids`` ends ``within`` seconds from now; one that does not is killed
    (it is this test's) and named."""
    left = still_alive(pids, within)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == [], f"still running {within:g} s after their run: {[cmdline(p) for p in left]}"
