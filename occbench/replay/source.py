"""The demonstration dataset a replay reads: checked as a whole, then episode by episode.

The folder is opened read-only through LeRobot (nothing is written to it). A
dataset LeRobot cannot open, or one occbench did not write, refuses the replay;
an episode without its occbench record, with states missing or not finite, or
recorded on another model is refused alone, with the reason.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.dataset import sidecar
from occbench.dataset.errors import DatasetRefused
from occbench.dataset.format import SIM_STATE_KEY as STATE_KEY
from occbench.dataset.format import episode_columns, episode_video, open_lerobot
from occbench.replay.errors import EpisodeError, ReplayError

LEROBOT_INDEX_KEYS = frozenset({"timestamp", "frame_index", "episode_index", "index", "task_index"})


@dataclass(frozen=True)
class SourceEpisode:
    """One readable episode: its occbench record and its stored columns, exactly.

    Attributes:
        index: the episode index in the input dataset.
        record: occbench's record of it (``meta/occbench/episodes``).
        columns: every non-video feature but LeRobot's own indices, (T, ...) each.
    """

    index: int
    record: dict[str, Any]
    columns: dict[str, np.ndarray]

    @property
    def states(self) -> np.ndarray:
        """(T, S) float64 MuJoCo states."""
        return self.columns[STATE_KEY]

    def __len__(self) -> int:
        return len(self.states)


class Source:
    """A recorded occbench dataset, opened for reading.

    Args:
        root: the dataset folder (written by ``occbench collect`` or by a replay).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if not (self.root / "meta" / "info.json").is_file():
            raise ReplayError(f"{self.root} is not a LeRobot dataset (no meta/info.json)")
        try:
            self.spec = sidecar.read_spec(self.root)
        except DatasetRefused as exc:
            raise ReplayError(str(exc)) from None
        try:
            self.dataset = open_lerobot(self.root)
        except Exception as exc:  # noqa: BLE001  (any reason LeRobot gives is the reason)
            raise ReplayError(
                f"{self.root}: LeRobot cannot open it ({type(exc).__name__}: {exc})"
            ) from None
        self.features: dict[str, dict[str, Any]] = dict(self.dataset.meta.features)
        if STATE_KEY not in self.features:
            raise ReplayError(f"{self.root} has no {STATE_KEY} feature: it cannot be replayed")
        self.records = {int(r["episode_index"]): r for r in sidecar.read_episodes(self.root)}
        self.replay_info = self._replay_info()

    def _replay_info(self) -> dict[str, Any]:
        path = self.root / sidecar.SIDECAR / "replay.json"
        return json.loads(path.read_text()) if path.is_file() else {}

    @property
    def copied_keys(self) -> list[str]:
        """Non-video features a replay carries over unchanged."""
        return [
            k
            for k, f in self.features.items()
            if f["dtype"] != "video" and f["dtype"] != "image" and k not in LEROBOT_INDEX_KEYS
        ]

    @property
    def episode_indices(self) -> list[int]:
        """Every episode LeRobot or occbench knows of, whether complete or not."""
        return sorted(set(range(int(self.dataset.meta.total_episodes))) | set(self.records))

    def model_xml(self, model_hash: str) -> str:
        """The stored model of ``model_hash``, or a refusal naming the file."""
        path = self.root / sidecar.SIDECAR / f"model_{model_hash}.xml"
        if not path.is_file():
            raise ReplayError(f"{path} is missing: the dataset's model was not stored")
        return path.read_text()

    def check_videos(self, index: int, frames: int) -> None:
        """Decode every stored video of an episode; an ``EpisodeError`` names the first bad one."""
        import av

        for key, f in self.features.items():
            if f["dtype"] != "video":
                continue
            try:
                n = len(episode_video(self.dataset, index, key))
            except (av.error.FFmpegError, OSError, ValueError) as exc:
                raise EpisodeError(index, f"its {key} video cannot be decoded ({exc})") from None
            if n != frames:
                raise EpisodeError(
                    index, f"its {key} video decodes to {n} frames, the episode has {frames}"
                )

    def episode(self, index: int) -> SourceEpisode:
        """One episode, checked; an ``EpisodeError`` says why it cannot be replayed."""
        record = self.records.get(index)
        if record is None:
            raise EpisodeError(index, "it has no occbench record (its save never finished)")
        if index >= int(self.dataset.meta.total_episodes):
            raise EpisodeError(index, "LeRobot has no such episode (the dataset is incomplete)")
        if record.get("model_hash") != self.spec.model_hash:
            raise EpisodeError(
                index,
                f"recorded on model {str(record.get('model_hash'))[:12]}, the dataset's model is "
                f"{self.spec.model_hash[:12]}",
            )
        try:
            columns = episode_columns(self.dataset, index, self.copied_keys)
        except Exception as exc:  # noqa: BLE001  (a torn parquet file fails in many ways)
            raise EpisodeError(
                index, f"its rows cannot be read ({type(exc).__name__}: {exc})"
            ) from None
        states = columns[STATE_KEY]
        if len(states) != int(record["length"]):
            raise EpisodeError(
                index, f"{len(states)} states stored, its record says {record['length']}"
            )
        bad = np.flatnonzero(~np.isfinite(states).all(axis=1))
        if bad.size:
            raise EpisodeError(index, f"the state of frame {int(bad[0])} is missing (not finite)")
        return SourceEpisode(index, record, columns)
