"""What goes wrong in a replay: a dataset that cannot be read, or one episode that cannot."""

from __future__ import annotations

from occbench.errors import OccbenchError


class ReplayError(OccbenchError, ValueError):
    """The input dataset, the output folder or the settings refuse the whole replay."""


class EpisodeError(OccbenchError, ValueError):
    """One episode cannot be replayed; the others still are.

    Attributes:
        episode_index: the episode of the input dataset.
        reason: why, in one line.
    """

    def __init__(self, episode_index: int, reason: str) -> None:
        super().__init__(f"episode {episode_index}: {reason}")
        self.episode_index = episode_index
        self.reason = reason
