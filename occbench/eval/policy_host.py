"""The policy's own process: it builds the policy and answers its worker's requests.

Started by ``occbench.eval.isolation.PolicyProcess`` as ``python -m
occbench.eval.policy_host FD``, FD one end of a socket pair. Each request is a
``wire`` message ``{"op": ..., ...}`` and gets one reply, ``{"ok": value}`` or
``{"error": "Type: reason"}``; whatever the policy raises (KeyboardInterrupt and
SystemExit included) becomes an error reply, so only a crash or a hang ends the
process. It holds no env: the policy sees observations and returns actions, nothing
else. It dies with its worker, and leaves Ctrl-C to it (``occbench.tether``: tied when
``-m`` imports occbench, before this module's imports).
"""

from __future__ import annotations

import dataclasses
import sys
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from occbench.eval import wire

OPS = ("build", "reset", "act", "extra", "unsupported")


class _Host:
    """The requests a worker may make, one method each (``OPS``)."""

    def __init__(self) -> None:
        self.policy: Any = None
        self.problems: dict[str, Any] = {}

    def build(self, policy: str, options: dict[str, str]) -> dict[str, Any]:
        import occbench  # noqa: F401  (GL backend before mujoco, as in a worker)
        from occbench.policies import registry

        self.policy, _ = registry.build(policy, options)
        info = getattr(self.policy, "run_info", None)
        return {
            "needs": dataclasses.asdict(self.policy.needs),
            "info": dict(info()) if callable(info) else None,
        }

    def reset(self, task: str, seed: Any, init_index: Any, options: dict[str, Any]) -> None:
        from occbench import catalog
        from occbench.protocol import EpisodeContext

        if task not in self.problems:
            self.problems[task] = catalog.load(task)
        ctx = EpisodeContext(task, self.problems[task], None, seed, init_index, options)
        self.policy.reset(ctx)

    def act(self, observation: dict[str, Any]) -> np.ndarray:
        out = np.asarray(self.policy.act(observation))
        if out.dtype.kind not in wire.NUMERIC_KINDS:
            out = out.astype(np.float64)  # raises, with its reason, if it is not numbers
        return out

    def extra(self) -> dict[str, Any]:
        get_extra = getattr(self.policy, "episode_extra", None)
        return dict(get_extra()) if callable(get_extra) else {}

    def unsupported(self, task: str) -> str | None:
        check = getattr(self.policy, "unsupported", None)
        return check(task) if callable(check) else None


def _kind(exc: BaseException) -> str:
    """How the worker takes an error: ``unavailable`` stops the run, ``usage`` is a refusal
    in the policy's own words (an ``OccbenchError``), ``error`` costs the episode."""
    from occbench.errors import OccbenchError
    from occbench.protocol import PolicyUnavailable

    if isinstance(exc, PolicyUnavailable):
        return "unavailable"
    return "usage" if isinstance(exc, OccbenchError) else "error"


def serve(conn: Connection) -> None:
    """Answer requests until ``close`` or until the worker's end of the pipe closes."""
    host = _Host()
    while True:
        try:
            request = wire.decode(conn.recv_bytes())
        except (EOFError, OSError):
            return
        op = request.pop("op", None)
        try:
            if op == "close":
                reply: dict[str, Any] = {"ok": None}
            elif op not in OPS:
                reply = {"error": f"no request {op!r}; requests are {', '.join(OPS)}"}
            else:
                reply = {"ok": getattr(host, str(op))(**request)}
        except BaseException as exc:  # the policy's failure is its episode's, not the process's
            reply = {"error": f"{type(exc).__name__}: {exc}", "kind": _kind(exc)}
        try:
            payload = wire.encode(reply)
        except wire.WireError as exc:
            payload = wire.encode({"error": f"the policy's answer to {op}: {exc}"})
        try:
            conn.send_bytes(payload)
        except OSError:  # the worker is gone (it gave this process up): so is its request
            return
        if op == "close":
            return


def main(argv: list[str] | None = None) -> None:
    """``python -m occbench.eval.policy_host FD``."""
    fd = int((argv or sys.argv[1:])[0])
    serve(Connection(fd))


if __name__ == "__main__":
    main()
