"""Action-Entropy View Selection: the auxiliary view whose action tokens the model is surest of.

``H_v`` is the mean, over the ``N_a`` action tokens of view ``v``'s generated sequence, of
the Shannon entropy (nats) of the model's next-token distribution; the selected view is
``argmin_v H_v`` (ties go to the view listed first). ``ViewSelector`` holds the
schedule: it re-selects every ``interval`` (30) policy steps and records each round.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch

from occbench.policies.univiewvla.errors import AuxViewError

MODES = ("auto", "fixed")


def mean_entropy(probs: torch.Tensor) -> float:
    """Mean Shannon entropy (nats) of ``(N_a, V)`` distributions (rows sum to 1)."""
    probs = torch.as_tensor(probs, dtype=torch.float64)
    if probs.ndim != 2 or probs.shape[0] == 0:
        raise AuxViewError(
            f"expected (N_a, V) distributions with N_a >= 1, got {tuple(probs.shape)}"
        )
    return float(torch.special.entr(probs).sum(-1).mean())


def select_view(entropies: Mapping[str, float]) -> str:
    """The view of lowest mean action entropy; the first listed wins a tie."""
    if not entropies:
        raise AuxViewError("no candidate views to select from")
    return min(entropies, key=lambda v: entropies[v])


@dataclass(frozen=True)
class SelectionConfig:
    """How the auxiliary view is chosen during an episode.

    Attributes:
        views: candidate auxiliary cameras (``ring_060``, ..., ``overhead``).
        mode: ``auto`` (entropy selection among ``views``) or ``fixed`` (always
            ``fixed_view``: the paper's Manual row).
        fixed_view: the camera used in ``fixed`` mode.
        interval: policy steps between re-selections (30 in the paper).
        full: generate full ``grid**2``-token views instead of compact ones (for the
            latency comparison).
    """

    views: tuple[str, ...]
    mode: str = "auto"
    fixed_view: str | None = None
    interval: int = 30
    full: bool = False

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise AuxViewError(f"mode {self.mode!r} is not one of {MODES}")
        if not self.views:
            raise AuxViewError("SelectionConfig.views is empty; list the candidate auxiliary views")
        if self.mode == "fixed" and self.fixed_view not in self.views:
            raise AuxViewError(
                f"fixed mode needs fixed_view among the candidate views {self.views}, "
                f"got {self.fixed_view!r}"
            )
        if self.interval < 1:
            raise AuxViewError(f"interval must be at least 1 policy step, got {self.interval}")


class ViewSelector:
    """The selection schedule of one episode: when to re-select, among which views, and the log.

    Usage per policy query at step ``s``: ``views = selector.candidates(s)``; generate each;
    if ``len(views) > 1`` (or a round is due) call ``selector.update(s, entropies)``;
    act with ``selector.current``.
    """

    def __init__(self, config: SelectionConfig) -> None:
        self.config = config
        self.history: list[dict[str, Any]] = []
        self._current: str | None = None
        self._last: int | None = None

    def reset(self) -> None:
        """Forget the episode's selections (call at episode start)."""
        self.history = []
        self._current = None
        self._last = None

    def due(self, step: int) -> bool:
        """Whether a selection round is due at policy step ``step``."""
        return self._last is None or step - self._last >= self.config.interval

    def candidates(self, step: int) -> tuple[str, ...]:
        """The views to generate at ``step``: all candidates in a due ``auto`` round, else one."""
        cfg = self.config
        if cfg.mode == "fixed":
            return (cfg.fixed_view,)
        if self.due(step):
            return cfg.views
        return (self._current,)

    @property
    def current(self) -> str:
        """The view selected in the latest round."""
        if self._current is None:
            raise AuxViewError("no view selected yet; call update() at the first step")
        return self._current

    def update(self, step: int, entropies: Mapping[str, float]) -> str:
        """Close a due round with the candidates' mean action entropies; return the choice.

        Outside a due round the call is ignored (the current view stays) and nothing is
        recorded. Each round is recorded as ``{"step", "view", "entropies"}``.
        """
        if not self.due(step):
            return self.current
        unknown = [v for v in entropies if v not in self.config.views]
        if unknown:
            raise AuxViewError(f"views {unknown} are not candidates {self.config.views}")
        if self.config.mode == "fixed":
            view = self.config.fixed_view
        else:
            view = select_view({v: entropies[v] for v in self.config.views if v in entropies})
        self._current, self._last = view, step
        self.history.append(
            {
                "step": int(step),
                "view": view,
                "entropies": {v: float(h) for v, h in entropies.items()},
            }
        )
        return view
