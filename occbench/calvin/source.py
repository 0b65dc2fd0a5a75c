"""A CALVIN split on disk (CALVIN's dataset format), read-only, frame by frame.

The folder holds one ``episode_XXXXXXX.npz`` per frame (``actions``, ``rel_actions``,
``robot_obs``, ``scene_obs``, ``rgb_static``, ``rgb_gripper``, depth images),
``ep_start_end_ids.npy`` (first and last frame of each episode, inclusive) and,
optionally, ``lang_annotations/auto_lang_ann.npy`` (instructions for frame windows)
and ``scene_info.npy`` (the frame range of each scene in a split that mixes scenes, as
ABC->D's training split does); both are pickled dicts, read with ``allow_pickle``:
open only splits you trust.
A split that lacks its episode list, or whose list or annotations cannot be read,
refuses the replay; a frame that is missing or broken fails its episode alone.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.calvin.errors import CalvinError
from occbench.replay.errors import EpisodeError

EPISODES_FILE = "ep_start_end_ids.npy"
LANG_FILE = Path("lang_annotations") / "auto_lang_ann.npy"
SCENE_FILE = "scene_info.npy"
_SCENE_KEY = re.compile(r"^calvin_scene_([A-D])$")
VECTORS = {"actions": 7, "rel_actions": 7, "robot_obs": 15}
FRAME_KEYS = frozenset({*VECTORS, "scene_obs", "rgb_static", "rgb_gripper"})
"""What is read of a frame (depth and tactile images are left on disk)."""
NO_TASK = ""


def frame_file(root: Path, frame: int) -> Path:
    """The file of CALVIN frame ``frame``."""
    return root / f"episode_{frame:07d}.npz"


@dataclass(frozen=True)
class CalvinFrame:
    """One recorded frame, as stored.

    Attributes:
        index: CALVIN's frame index (the number in its file name).
        actions: (7,) absolute TCP position, Euler angles, gripper.
        rel_actions: (7,) relative action.
        robot_obs: (15,) CALVIN's robot observation.
        scene_obs: (24,) CALVIN's scene observation.
        rgb_static: (H, W, 3) uint8.
        rgb_gripper: (h, w, 3) uint8, or None when the split has no gripper camera.
    """

    index: int
    actions: np.ndarray
    rel_actions: np.ndarray
    robot_obs: np.ndarray
    scene_obs: np.ndarray
    rgb_static: np.ndarray
    rgb_gripper: np.ndarray | None


@dataclass(frozen=True)
class CalvinEpisode:
    """One episode of the split: frames ``start`` .. ``end`` inclusive.

    Attributes:
        index: its row in ``ep_start_end_ids.npy``.
        start: its first frame.
        end: its last frame.
        tasks: the instruction of each frame ('' where no annotation covers it).
        annotations: the covering annotation's row of each frame (-1 where none).
    """

    index: int
    start: int
    end: int
    tasks: tuple[str, ...]
    annotations: tuple[int, ...]

    def __len__(self) -> int:
        return self.end - self.start + 1


class CalvinSplit:
    """A CALVIN split folder (``training/`` or ``validation/`` of a CALVIN dataset).

    Args:
        root: the folder holding ``ep_start_end_ids.npy`` and the frames.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        path = self.root / EPISODES_FILE
        if not path.is_file():
            raise CalvinError(f"{self.root} is not a CALVIN split (no {EPISODES_FILE})")
        try:
            ids = np.load(path, allow_pickle=False)
        except Exception as exc:  # noqa: BLE001  (a torn file fails in many ways)
            raise CalvinError(f"{path} cannot be read ({type(exc).__name__}: {exc})") from None
        ids = np.atleast_2d(ids)
        if ids.ndim != 2 or ids.shape[1] != 2 or not np.issubdtype(ids.dtype, np.integer):
            raise CalvinError(f"{path} holds {ids.dtype} {ids.shape}, not (N, 2) frame indices")
        bad = np.flatnonzero((ids[:, 0] > ids[:, 1]) | (ids[:, 0] < 0))
        if bad.size:
            row = int(bad[0])
            raise CalvinError(f"{path}: episode {row} runs from {ids[row, 0]} to {ids[row, 1]}")
        self.ids = ids.astype(np.int64)
        self.windows, self.instructions = self._annotations()
        self.scenes = self._scenes()
        self.first = self._first_frame()

    def _scenes(self) -> dict[str, tuple[int, int]]:
        path = self.root / SCENE_FILE
        if not path.is_file():
            return {}
        try:
            data = dict(np.load(path, allow_pickle=True).item())
            ranges = {str(k): (int(v[0]), int(v[1])) for k, v in data.items()}
        except Exception as exc:  # noqa: BLE001
            raise CalvinError(
                f"{path} is not CALVIN's scene file ({type(exc).__name__}: {exc})"
            ) from None
        out = {}
        for key, span in ranges.items():
            m = _SCENE_KEY.match(key)
            if m is None:
                raise CalvinError(f"{path}: {key!r} is not one of calvin_scene_A .. _D")
            out[m.group(1)] = span
        return out

    def scene_of(self, row: int) -> str:
        """The scene of episode ``row`` from ``scene_info.npy`` (``A`` .. ``D``)."""
        start, end = int(self.ids[row, 0]), int(self.ids[row, 1])
        for scene, (a, b) in sorted(self.scenes.items()):
            if a <= start and end <= b:
                return scene
        raise EpisodeError(row, f"frames {start}..{end} lie in no one scene of {SCENE_FILE}")

    def _annotations(self) -> tuple[np.ndarray, list[str]]:
        path = self.root / LANG_FILE
        if not path.is_file():
            return np.zeros((0, 2), dtype=np.int64), []
        try:
            data = np.load(path, allow_pickle=True).item()
            ann = [str(a) for a in data["language"]["ann"]]
            indx = np.asarray(data["info"]["indx"], dtype=np.int64).reshape(-1, 2)
        except Exception as exc:  # noqa: BLE001
            raise CalvinError(
                f"{path} is not CALVIN's annotation file ({type(exc).__name__}: {exc})"
            ) from None
        if len(ann) != len(indx):
            raise CalvinError(f"{path}: {len(ann)} instructions for {len(indx)} windows")
        return indx, ann

    def _first_frame(self) -> CalvinFrame:
        """The first readable frame: it fixes the image sizes of the dataset."""
        for row in range(len(self.ids)):
            try:
                return self.read_frame(row, int(self.ids[row, 0]))
            except EpisodeError:
                continue
        raise CalvinError(f"{self.root}: no episode's first frame can be read")

    @property
    def static_size(self) -> tuple[int, int]:
        """(H, W) of ``rgb_static``."""
        return self.first.rgb_static.shape[:2]  # type: ignore[return-value]

    @property
    def gripper_size(self) -> tuple[int, int] | None:
        """(h, w) of ``rgb_gripper``, or None without a gripper camera."""
        g = self.first.rgb_gripper
        return None if g is None else g.shape[:2]  # type: ignore[return-value]

    def __len__(self) -> int:
        return len(self.ids)

    def episode(self, row: int) -> CalvinEpisode:
        """Episode ``row`` with each frame's instruction (the covering annotation that began
        last; an earlier one in the file wins a tie)."""
        start, end = int(self.ids[row, 0]), int(self.ids[row, 1])
        n = end - start + 1
        best = np.full(n, -1, dtype=np.int64)
        best_start = np.full(n, -1, dtype=np.int64)
        for k, (a, b) in enumerate(self.windows):
            lo, hi = max(int(a), start), min(int(b), end)
            if lo > hi:
                continue
            sl = slice(lo - start, hi - start + 1)
            later = best_start[sl] < a
            best[sl] = np.where(later, k, best[sl])
            best_start[sl] = np.where(later, a, best_start[sl])
        tasks = tuple(self.instructions[k] if k >= 0 else NO_TASK for k in best)
        return CalvinEpisode(row, start, end, tasks, tuple(int(k) for k in best))

    def read_frame(self, row: int, frame: int) -> CalvinFrame:
        """Frame ``frame`` of episode ``row``, checked; an ``EpisodeError`` says what is wrong."""
        path = frame_file(self.root, frame)
        if not path.is_file():
            raise EpisodeError(row, f"frame {frame} is missing ({path.name})")
        try:
            with np.load(path, allow_pickle=False) as z:
                data: dict[str, Any] = {k: z[k] for k in z.files if k in FRAME_KEYS}
        except Exception as exc:  # noqa: BLE001
            raise EpisodeError(
                row, f"frame {frame} cannot be read ({path.name}: {type(exc).__name__})"
            ) from None
        for key, size in {**VECTORS, "scene_obs": None, "rgb_static": None}.items():
            if key not in data:
                raise EpisodeError(row, f"frame {frame} has no {key} ({path.name})")
            if size is not None and np.shape(data[key]) != (size,):
                raise EpisodeError(
                    row, f"frame {frame}: {key} has shape {np.shape(data[key])}, not ({size},)"
                )
        for key in (*VECTORS, "scene_obs"):
            v = np.asarray(data[key])
            if v.ndim != 1 or not np.issubdtype(v.dtype, np.number) or not np.isfinite(v).all():
                raise EpisodeError(row, f"frame {frame}: {key} is not finite ({path.name})")
        images = {}
        for key in ("rgb_static", "rgb_gripper"):
            if key not in data:
                continue
            img = np.asarray(data[key])
            if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                raise EpisodeError(
                    row, f"frame {frame}: {key} is {img.dtype} {img.shape}, not (H, W, 3) uint8"
                )
            images[key] = img
        if hasattr(self, "first"):
            for key, want in (
                ("rgb_static", self.first.rgb_static),
                ("rgb_gripper", self.first.rgb_gripper),
            ):
                got = images.get(key)
                if (got is None) != (want is None) or (
                    got is not None and want is not None and got.shape != want.shape
                ):
                    shape = None if got is None else got.shape
                    expect = None if want is None else want.shape
                    raise EpisodeError(
                        row, f"frame {frame}: {key} is {shape}, the split's is {expect}"
                    )
        return CalvinFrame(
            frame,
            np.asarray(data["actions"], dtype=np.float64),
            np.asarray(data["rel_actions"], dtype=np.float64),
            np.asarray(data["robot_obs"], dtype=np.float64),
            np.asarray(data["scene_obs"], dtype=np.float64),
            images["rgb_static"],
            images.get("rgb_gripper"),
        )

    def frames(self, episode: CalvinEpisode) -> Iterator[CalvinFrame]:
        """The episode's frames in order, each read and checked when it is reached."""
        for frame in range(episode.start, episode.end + 1):
            yield self.read_frame(episode.index, frame)
