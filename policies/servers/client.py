"""What every policy-server client shares: the prompt, the timed calls, the open-loop chunk.

A client subclass opens its connection in ``_connect`` (raising ``PolicyError`` when the
server is not there), answers ``connected``, and turns one observation into one action
chunk in ``_infer`` (raising ``ConnectionError`` when the connection is lost, after
``close``). This base gives it the policy protocol: ``reset`` takes the episode's prompt
and reopens a lost connection (``PolicyUnavailable`` when it cannot, so the runner stops
and ``--resume`` finishes later), ``act`` plays the first ``replan`` actions of each
chunk, and ``episode_extra`` records each call's round trip.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from occbench.policies.base import PolicyUnavailable
from occbench.policies.registry import PolicyError
from occbench.protocol import EpisodeContext


class ServedPolicy:
    """A policy whose model runs behind a server; subclasses speak one protocol."""

    config: Any  # a frozen dataclass with ``replan`` and ``instruction``

    def __init__(self) -> None:
        self.prompt = ""
        self.latency_ms: list[float] = []

    @property
    def connected(self) -> bool:
        """Whether a connection is open."""
        raise NotImplementedError

    def _connect(self) -> Any:
        raise NotImplementedError

    def _infer(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError

    def reset(self, task: EpisodeContext) -> None:
        """A new episode: its prompt, no latencies yet, and a connection (reopened if lost)."""
        self.prompt = self.config.instruction or task.problem.language
        self.latency_ms = []
        if not self.connected:
            try:
                self._connect()
            except (PolicyError, OSError) as exc:
                raise PolicyUnavailable(str(exc)) from None

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The first ``replan`` actions of the server's chunk (the runner plays them open loop)."""
        return self._infer(observation)[: self.config.replan]

    def episode_extra(self) -> dict[str, Any]:
        """The episode's calls and each call's round trip in milliseconds."""
        return {"server_calls": len(self.latency_ms), "latency_ms": list(self.latency_ms)}
