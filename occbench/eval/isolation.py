"""Where a scored policy runs: in its own process (``process``) or in the env's (``none``).

Isolated, the policy is built and called in a child process (``policy_host``) that
holds no env: the worker sends it observations (numpy arrays) and gets actions back
over a socket pair, in ``wire``'s pickle-free messages, so nothing the policy does
(patching ``OccEnv.step``, walking the call stack to the env) reaches what it is
scored on. A policy that reads the live simulation (``Needs.privileged``, the scripted
expert) cannot cross a process boundary and runs in the env's process.

``auto`` (the default) is ``process`` for every policy but those; the run's manifest
records which (``policy.isolation``), and the vision leaderboard takes only
``process`` runs. A process boundary is not a sandbox: the policy runs as the same
user, with the same files; it stops a policy from changing the simulation, not a
program written to forge a run folder (``leaderboard verify`` re-runs episodes).
"""

from __future__ import annotations

import dataclasses
import os
import socket
import subprocess
import sys
from multiprocessing.connection import Connection
from typing import Any

from occbench.eval import wire
from occbench.protocol import EpisodeContext, PolicyUnavailable
from occbench.tether import starting_workers

MODES = ("auto", "process", "none")
"""``--isolation`` values; ``auto`` resolves to ``process`` or (a privileged policy) ``none``."""
CLOSE_WAIT_S = 5.0


class PolicyFailed(Exception):
    """The policy, in its own process, failed a request; ``str()`` is the episode's reason.

    ``message``: the reason without its exception type, for refusals in the policy's words.
    """

    def __init__(self, reason: str, message: str | None = None) -> None:
        super().__init__(reason)
        self.message = reason if message is None else message


class PolicyProcess:
    """A policy running in its own process, called as a policy in this one.

    It has the policy's ``needs`` and ``reset``/``act``/``episode_extra``/``unsupported``;
    ``info`` is the policy's ``run_info()`` (what the manifest records of it, e.g. a
    server's metadata). A request that does not complete (the process died, a step
    timeout interrupted it) leaves it ``broken``: ``revive()`` starts a fresh process.
    """

    def __init__(self, policy: str, options: dict[str, str]) -> None:
        self.policy, self.options = policy, dict(options)
        self.proc: subprocess.Popen[bytes] | None = None
        self.conn: Connection | None = None
        self.broken = True
        self.needs: Any = None
        self.info: dict[str, Any] | None = None
        self.revive()

    def revive(self) -> None:
        """Start the policy's process and build the policy there, if it is not running.

        Raises ``registry.PolicyError`` (with the policy's own reason) if it fails to start.
        """
        from occbench.policies.base import Needs
        from occbench.policies.registry import PolicyError

        if not self.broken:
            return
        self.close()
        ours, theirs = socket.socketpair()
        with starting_workers():  # it dies with this process, and leaves Ctrl-C to it
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "occbench.eval.policy_host", str(theirs.fileno())],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
            env=env,
        )
        theirs.close()
        self.conn = Connection(ours.detach())
        self.broken = False
        try:
            ready = self._call("build", policy=self.policy, options=self.options)
            fields = {f.name for f in dataclasses.fields(Needs)}
            needs = ready.get("needs") if isinstance(ready, dict) else None
            if not isinstance(needs, dict) or set(needs) - fields:
                raise PolicyFailed(f"its needs {needs!r} are not a Needs")
            needs["cameras"] = tuple(needs.get("cameras") or ())
            self.needs, self.info = Needs(**needs), ready.get("info")
        except (PolicyFailed, PolicyUnavailable) as exc:
            self.close()
            reason = getattr(exc, "message", str(exc))
            if not reason.startswith("policy "):
                reason = f"policy {self.policy!r} failed to start in its own process: {reason}"
            raise PolicyError(reason) from None

    def _call(self, op: str, **args: Any) -> Any:
        if self.broken or self.conn is None:
            raise PolicyFailed("the policy's process was lost in an earlier request")
        try:
            self.conn.send_bytes(wire.encode({"op": op, **args}))
            data = self.conn.recv_bytes()
        except (EOFError, OSError):
            self.broken = True
            raise PolicyFailed(f"the policy's process died ({self._exit()})") from None
        except BaseException:  # a step timeout or Ctrl-C mid-request: its answer comes late
            self.broken = True
            raise
        try:
            reply = wire.decode(data)
        except wire.WireError as exc:
            self.broken = True
            raise PolicyFailed(f"the policy's process sent {exc}") from None
        if not isinstance(reply, dict) or not ({"ok", "error"} & set(reply)):
            self.broken = True
            raise PolicyFailed("the policy's process answered something that is not a reply")
        if "error" in reply:
            reason = str(reply["error"])
            if reply.get("kind") == "unavailable":
                raise PolicyUnavailable(reason.partition(": ")[2] or reason)
            usage = reply.get("kind") == "usage"
            raise PolicyFailed(reason, reason.partition(": ")[2] if usage else None)
        return reply["ok"]

    def _exit(self) -> str:
        if self.proc is None:
            return "not started"
        try:
            code = self.proc.wait(timeout=CLOSE_WAIT_S)
        except subprocess.TimeoutExpired:
            return "closed its pipe"
        return f"signal {-code}" if code < 0 else f"exit code {code}"

    def reset(self, task: EpisodeContext) -> None:
        """Start an episode: the policy's process rebuilds the context from the task id."""
        self._call(
            "reset",
            task=task.task_id,
            seed=task.seed,
            init_index=task.init_index,
            options=dict(task.options),
        )

    def act(self, observation: dict[str, Any]) -> Any:
        """The policy's action (or chunk) for ``observation``."""
        return self._call("act", observation=observation)

    def episode_extra(self) -> dict[str, Any]:
        """The policy's ``episode_extra()`` ({} if it has none)."""
        out = self._call("extra")
        return out if isinstance(out, dict) else {}

    def unsupported(self, task: str) -> str | None:
        """The policy's ``unsupported(task)`` (None if it has none)."""
        out = self._call("unsupported", task=task)
        return None if out is None else str(out)

    def close(self) -> None:
        """End the policy's process (at once if a request of it did not complete)."""
        if self.conn is not None:
            if not self.broken:
                try:
                    self.conn.send_bytes(wire.encode({"op": "close"}))
                except OSError:
                    pass
            self.conn.close()
            self.conn = None
        if self.proc is not None and self.broken:
            self.proc.kill()
        if self.proc is not None:
            try:
                self.proc.wait(timeout=CLOSE_WAIT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self.proc = None
        self.broken = True


def open_policy(policy: str, options: dict[str, str], mode: str) -> tuple[Any, str]:
    """The policy to call and the isolation it runs under (``mode``: one of ``MODES``).

    ``auto``: its own process, unless it reads the live simulation (then this one).
    ``process`` for such a policy is refused: the simulation cannot be handed across.
    """
    from occbench.policies import registry

    if mode not in MODES:
        raise registry.PolicyError(f"--isolation {mode!r}: use one of {', '.join(MODES)}")
    if mode == "none":
        return registry.build(policy, options)[0], "none"
    isolated = PolicyProcess(policy, options)
    if not isolated.needs.privileged:
        return isolated, "process"
    isolated.close()
    if mode == "process":
        raise registry.PolicyError(
            f"--policy {policy} reads the live simulation (needs privileged), which cannot be "
            "handed to another process: use --isolation auto or none"
        )
    return registry.build(policy, options)[0], "none"


def close(policy: Any) -> None:
    """End ``policy``'s process if it has one."""
    if isinstance(policy, PolicyProcess):
        policy.close()
