"""Ring replay: re-render recorded demonstrations from extra cameras (``occbench replay``)."""

from occbench.replay.errors import EpisodeError, ReplayError
from occbench.replay.run import ReplayConfig, ReplaySummary, replay

__all__ = ["EpisodeError", "ReplayConfig", "ReplayError", "ReplaySummary", "replay"]
