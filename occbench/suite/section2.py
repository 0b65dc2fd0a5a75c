"""Section 2's ring statements, read on one expert episode's certificate trace.

The paper (section 2, on Task 6, scene8_moka): "the 120 degree view reveals the occluded
switch more clearly than the 300 degree view at step 80", and "the 240 degree view ... is
informative early but becomes self-occluded later". occbench reads them on a trace sampled
every 2nd frame (``certify_task(task, every=2)``):

* ``ring_120_at_80``, ``ring_300_at_80``: the knob's visible fraction at the frame after
  policy step 80. The first statement holds when ring_120 exceeds ring_300 by
  ``MARGIN_AT_80``.
* ``ring_240_early``: ring_240's mean over the first ``EARLY_FRAMES`` sampled frames (the
  init state, the warm-up and the first policy steps); ``ring_240_late``: its mean over the
  last ``LATE_FRAMES`` (the arm turning the knob, the pot on the cabinet). The second
  statement holds when early is at least ``EARLY_MIN`` and late is at least ``DROP`` below
  it. ``EARLY_MIN`` is the certificate's bar for a ring camera that sees the cue
  (``certify.RING_MIN``, 0.70): LIBERO's knob sits partly inside its stove, so even a clear
  view from 240 degrees sees 0.84-1.00 of it (median 0.89 over the expert's 50 episodes).
* ``ring_240_dip``, ``ring_240_dip_step``: ring_240's lowest mean over ``DIP_FRAMES``
  consecutive sampled frames after the warm-up, and the policy step that stretch starts at:
  where the arm hides the knob most (reported, not judged).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from occbench.protocol import WARMUP_STEPS
from occbench.suite.certify import RING_MIN

STEP = 80
MARGIN_AT_80 = 0.5
EARLY_FRAMES = 20
LATE_FRAMES = 10
EARLY_MIN = RING_MIN
DROP = 0.3
DIP_FRAMES = 20


@dataclass(frozen=True)
class RingStatements:
    """Section 2's numbers on one episode (see the module's docstring)."""

    init_index: int
    ring_120_at_80: float
    ring_300_at_80: float
    ring_240_early: float
    ring_240_late: float
    ring_240_dip: float
    ring_240_dip_step: int

    @property
    def sees_better_at_80(self) -> bool:
        """120 reveals the knob at step 80 more clearly than 300."""
        return self.ring_120_at_80 > self.ring_300_at_80 + MARGIN_AT_80

    @property
    def self_occluded_later(self) -> bool:
        """240 informative early, self-occluded later (while the arm turns the knob)."""
        return self.ring_240_early >= EARLY_MIN and self.ring_240_late < self.ring_240_early - DROP

    def as_json(self) -> dict[str, Any]:
        """The numbers and the two verdicts, for JSON."""
        return {
            **asdict(self),
            "sees_better_at_80": self.sees_better_at_80,
            "self_occluded_later": self.self_occluded_later,
        }


def statements(trace: Any) -> RingStatements:
    """Section 2's numbers on an ``EpisodeTrace`` sampled every 2nd frame."""
    frames = np.asarray(trace.frames)
    if len(frames) < 2 or frames[1] - frames[0] != 2:
        raise ValueError("section 2's statements are read on a trace sampled every 2nd frame")
    at = int(np.searchsorted(frames, WARMUP_STEPS + STEP))
    if at >= len(frames) or frames[at] != WARMUP_STEPS + STEP:
        raise ValueError(f"the episode ended before policy step {STEP}")
    r240 = np.asarray(trace.fractions["ring_240"], dtype=np.float64)
    after = r240[frames > WARMUP_STEPS]
    window = np.convolve(after, np.ones(DIP_FRAMES) / DIP_FRAMES, mode="valid")
    k = int(np.argmin(window))
    return RingStatements(
        init_index=int(trace.init_index),
        ring_120_at_80=float(trace.fractions["ring_120"][at]),
        ring_300_at_80=float(trace.fractions["ring_300"][at]),
        ring_240_early=float(r240[:EARLY_FRAMES].mean()),
        ring_240_late=float(r240[-LATE_FRAMES:].mean()),
        ring_240_dip=float(window[k]),
        ring_240_dip_step=int(frames[frames > WARMUP_STEPS][k] - WARMUP_STEPS),
    )


def summary(rows: list[RingStatements]) -> dict[str, Any]:
    """Median, min and max of each number over episodes, and how many hold each statement."""
    out: dict[str, Any] = {"episodes": len(rows)}
    for name in ("ring_120_at_80", "ring_300_at_80", "ring_240_early", "ring_240_late",
                 "ring_240_dip", "ring_240_dip_step"):  # fmt: skip
        v = np.array([getattr(r, name) for r in rows], dtype=np.float64)
        out[name] = {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}
    out["sees_better_at_80"] = sum(r.sees_better_at_80 for r in rows)
    out["self_occluded_later"] = sum(r.self_occluded_later for r in rows)
    out["ring_120_above_300_at_80"] = sum(r.ring_120_at_80 > r.ring_300_at_80 for r in rows)
    return out
