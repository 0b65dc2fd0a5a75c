"""Scoring's errors: runs, submissions, the occlusion gap and the policy wire."""

from __future__ import annotations

from occbench.errors import OccbenchError


class SubmissionError(OccbenchError, ValueError):
    """A run the leaderboard refuses, with the reason."""


class RunError(OccbenchError, ValueError):
    """A run that cannot start or resume as asked."""


class GapError(OccbenchError, ValueError):
    """Runs that cannot be paired (missing, other init indices, other task files)."""


class WireError(ValueError):
    """A message that cannot be written (not JSON-able) or read (not one of ours)."""
