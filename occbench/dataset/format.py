"""Demonstrations: LeRobot v3.0 (parquet + mp4) through ``LeRobotDataset``, plus a sidecar.

Features: ``observation.images.<camera>`` (video, H x W x 3; under ``--conventions libero``
LeRobot's LIBERO keys and orientation, ``image``/``image2``), ``observation.state``
(float32, 8), ``action`` (float32, 7) and ``sim_state`` (float64, the flattened
MuJoCo state). The simulator state is kept outside ``observation.*`` on purpose:
LeRobot's ``dataset_to_policy_features`` takes every non-image ``observation.*`` key
as a policy input, and a vision policy must not silently read the simulator.
LeRobot keeps float64 features as parquet doubles, so the states are stored
exactly; its ``__getitem__`` turns them into float32 tensors, so the exact read path
is ``episode_states`` (the dataset's arrow view), never ``dataset[i]``.
mp4 is lossy: the images a state must reproduce are identified by the sha256 of
each frame as rendered during collection, kept in the sidecar (``occbench.dataset.sidecar``).

Episodes are saved one at a time and whole: each save resumes the dataset, adds
the buffered frames (no faster than LeRobot's streaming encoder takes them: at most
``ENCODER_LEAD`` frames ahead of it, so its final wait, 120 s in LeRobot 0.6.1, only
ever covers that many frames, however long the episode), saves the episode and
finalizes, inside a journal
(``occbench.dataset.journal``); Ctrl-C during a save is held until the save is done. Between
saves nothing is open, so a crash while recording loses only that episode.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyarrow as pa

from occbench.atomic import write_atomic
from occbench.dataset import conventions, journal, sidecar
from occbench.dataset.errors import DatasetRefused
from occbench.dataset.sidecar import DatasetSpec

VIDEO_CODEC = "h264"
ROBOT_TYPE = "panda"
STATE_NAMES = ["eef_x", "eef_y", "eef_z", "eef_rx", "eef_ry", "eef_rz", "finger_l", "finger_r"]
ACTION_NAMES = ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"]
ENCODER_LEAD = 64
"""Frames a save feeds LeRobot's streaming encoder ahead of what it has encoded."""
Progress = Callable[[int, int], None]
"""Told ``(frames encoded, frames in the episode)`` while a save runs."""


SIM_STATE_KEY = "sim_state"
"""The exact simulator state's feature: not under ``observation.``, so no LeRobot policy
takes it as an input."""


def image_key(camera: str) -> str:
    """The LeRobot feature name of a camera."""
    return f"observation.images.{camera}"


class EpisodeStart(Protocol):
    """Where an episode started: what its record names."""

    init_index: int
    seed: int


class Episode(Protocol):
    """An episode in memory, ``T`` frames, as ``DemoDataset.save`` stores it.

    The recorder's ``occbench.collect.recorder.RecordedEpisode`` is one; the format
    does not import the recorder (the recorder writes datasets, not the reverse).
    """

    start: EpisodeStart
    outcome: str
    images: dict[str, np.ndarray]
    state: np.ndarray
    sim_state: np.ndarray
    action: np.ndarray
    frame_success: np.ndarray
    final_state: np.ndarray
    success: bool
    subgoals: dict[str, bool]

    def __len__(self) -> int: ...


def conventions_of(spec: DatasetSpec) -> conventions.Conventions:
    """The dataset's image conventions (``occbench.dataset.conventions``)."""
    return conventions.get(spec.conventions)


def camera_keys(spec: DatasetSpec) -> dict[str, str]:
    """Recorded camera -> its feature name under the dataset's conventions."""
    conv = conventions_of(spec)
    return {c: conv.dataset_key(c) for c in spec.cameras}


def features(spec: DatasetSpec) -> dict[str, dict[str, Any]]:
    """The LeRobot features of an occbench dataset (image keys as its conventions name them)."""
    size = spec.image_size
    out: dict[str, dict[str, Any]] = {
        key: {
            "dtype": "video",
            "shape": (size, size, 3),
            "names": ["height", "width", "channels"],
        }
        for key in camera_keys(spec).values()
    }
    out["observation.state"] = {"dtype": "float32", "shape": (8,), "names": STATE_NAMES}
    out[SIM_STATE_KEY] = {"dtype": "float64", "shape": (spec.state_size,), "names": None}
    out["action"] = {"dtype": "float32", "shape": (7,), "names": ACTION_NAMES}
    return out


def repo_id(root: Path) -> str:
    """The name LeRobot knows a local dataset by (it is never pushed from here)."""
    return f"occbench/{Path(root).name}"


def rgb_encoder() -> Any:
    """LeRobot's video encoder settings for occbench datasets (h264)."""
    from lerobot.configs import RGBEncoderConfig

    return RGBEncoderConfig(vcodec=VIDEO_CODEC)


@contextlib.contextmanager
def held_interrupts() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) until the block is done, then raise it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


class DemoDataset:
    """An occbench demonstration dataset folder; ``create`` or ``resume`` one, then ``save``."""

    streaming = True
    """Encode videos from memory (LeRobot's streaming encoder) instead of through PNG files."""

    def __init__(self, root: Path, spec: DatasetSpec, recovered: str | None = None) -> None:
        self.root = Path(root)
        self.spec = spec
        self.recovered = recovered
        self._versions: dict[str, Any] | None = None

    @classmethod
    def create(cls, root: str | Path, spec: DatasetSpec, model_xml: str) -> DemoDataset:
        """A new, empty dataset; refuses a folder that exists. Made beside it, then renamed."""
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        from occbench import versions

        root = Path(root)
        if root.exists():
            raise DatasetRefused(
                f"{root} already exists; pass --resume to add episodes to it, "
                "or choose another --out"
            )
        staging = root.with_name(f".{root.name}.creating")
        shutil.rmtree(staging, ignore_errors=True)
        try:
            ds = LeRobotDataset.create(
                repo_id(root),
                fps=spec.fps,
                features=features(spec),
                root=staging,
                robot_type=ROBOT_TYPE,
                use_videos=True,
                rgb_encoder=rgb_encoder(),
            )
            ds.finalize()
            sidecar.write_spec(staging, spec, model_xml, {"created_with": versions.manifest()})
            staging.rename(root)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        return cls(root, spec)

    @classmethod
    def resume(cls, root: str | Path, spec: DatasetSpec, model_xml: str) -> DemoDataset:
        """An existing dataset to add episodes to; refuses one of another task or model."""
        root = Path(root)
        if not root.is_dir():
            raise DatasetRefused(f"no dataset at {root} to resume; drop --resume to create it")
        info = root / "meta" / "info.json"
        if not info.is_file():
            raise DatasetRefused(f"{root} is not a LeRobot dataset (no meta/info.json)")
        found = sidecar.read_spec(root)
        sidecar.check_matches(root, found, spec)
        recovered = journal.recover(root)
        total = json.loads(info.read_text())["total_episodes"]
        records = sidecar.count_episodes(root)
        if total != records:
            raise DatasetRefused(
                f"{root} has {total} LeRobot episodes but {records} occbench records: it was "
                "changed by another tool; collect into another --out"
            )
        xml = root / sidecar.SIDECAR / f"model_{spec.model_hash}.xml"
        if not xml.is_file():
            write_atomic(xml, model_xml)
        return cls(root, found, recovered)

    @property
    def records(self) -> list[dict[str, Any]]:
        """occbench's record of every episode saved, by index."""
        return sidecar.read_episodes(self.root)

    @property
    def num_episodes(self) -> int:
        """Episodes saved so far."""
        return sidecar.count_episodes(self.root)

    def _record(self, ep: Episode, index: int, device: str) -> dict[str, Any]:
        from occbench import versions

        if self._versions is None:
            self._versions = versions.installed()
        return {
            "episode_index": index,
            "task_id": self.spec.task_id,
            "task_sha256": self.spec.task_sha256,
            "model_hash": self.spec.model_hash,
            "init_index": ep.start.init_index,
            "seed": ep.start.seed,
            "success": ep.success,
            "outcome": ep.outcome,
            "length": len(ep),
            "device": device,
            "subgoals": ep.subgoals,
            "frame_success": "".join("1" if s else "0" for s in ep.frame_success),
            "frame_sha256": {
                c: [sidecar.image_sha256(img) for img in ep.images[c]] for c in self.spec.cameras
            },
            "final_state": ep.final_state.tolist(),
            "recorded_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "versions": self._versions,
        }

    def save(self, ep: Episode, device: str = "", progress: Progress | None = None) -> int:
        """Append one kept episode, all or nothing; its episode index.

        ``progress`` is told ``(frames encoded, frames)`` every few frames (any thread).
        """
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        if len(ep) == 0:
            raise ValueError("an episode without frames cannot be saved")
        index = self.num_episodes
        record = self._record(ep, index, device)
        with held_interrupts():
            journal.begin(self.root, index)
            try:
                # a queue that holds the whole episode: the streaming encoder drops
                # frames when its queue is full, and every frame is already in memory
                ds = LeRobotDataset.resume(
                    repo_id(self.root),
                    root=self.root,
                    rgb_encoder=rgb_encoder(),
                    streaming_encoding=self.streaming,
                    encoder_queue_maxsize=len(ep) + 1,
                )
                try:
                    conv, keys = conventions_of(self.spec), camera_keys(self.spec)
                    for t in range(len(ep)):
                        ds.add_frame(self._frame(ep, t, conv, keys))
                        _keep_pace(ds, t + 1, len(ep), progress)
                    ds.save_episode()
                finally:
                    ds.finalize()
                self._check_saved(ds.meta, index, len(ep))
                sidecar.write_episode(self.root, record)
            except BaseException:
                journal.rollback(self.root)
                raise
            journal.finish(self.root)
        return index

    def _check_saved(self, meta: Any, index: int, length: int) -> None:
        """Refuse a save that LeRobot reports as complete but is not (a video frame short)."""
        if meta.total_episodes != index + 1:
            raise RuntimeError(f"LeRobot saved episode {meta.total_episodes - 1}, expected {index}")
        latest = meta.latest_episode
        for key in camera_keys(self.spec).values():
            end, begin = (latest[f"videos/{key}/{side}_timestamp"][0] for side in ("to", "from"))
            frames = round((end - begin) * self.spec.fps)
            if frames != length:
                raise RuntimeError(
                    f"{key}: the video of episode {index} has {frames} frames, the episode {length}"
                )

    def _frame(self, ep: Episode, t: int, conv: Any, keys: dict[str, str]) -> dict[str, Any]:
        frame: dict[str, Any] = {key: conv.present(ep.images[c][t]) for c, key in keys.items()}
        frame["observation.state"] = ep.state[t].astype(np.float32)
        frame[SIM_STATE_KEY] = ep.sim_state[t].astype(np.float64)
        frame["action"] = ep.action[t].astype(np.float32)
        frame["task"] = self.spec.instruction
        return frame


def _encoder_backlog(ds: Any) -> int | None:
    """Frames queued for LeRobot's streaming encoder, not yet encoded (None: unknown).

    LeRobot 0.6.1 has no public call for it: its per-camera frame queues are read. An
    encoder thread that died gives None too: the next ``add_frame`` raises its error.
    """
    encoder = getattr(getattr(ds, "writer", None), "_streaming_encoder", None)
    queues = getattr(encoder, "_frame_queues", None)
    threads = getattr(encoder, "_threads", {})
    if not queues or not all(t.is_alive() for t in threads.values()):
        return None
    return max(q.qsize() for q in queues.values())


def _keep_pace(ds: Any, fed: int, total: int, progress: Progress | None) -> None:
    """Wait until the encoder is at most ``ENCODER_LEAD`` frames behind; report progress."""
    backlog = _encoder_backlog(ds)
    while backlog is not None and backlog > ENCODER_LEAD:
        time.sleep(0.005)
        backlog = _encoder_backlog(ds)
    if progress is not None and (fed % 16 == 0 or fed == total):
        progress(fed - (backlog or 0), total)


def open_lerobot(root: str | Path, **options: Any) -> Any:
    """The dataset as LeRobot opens it, offline, decoding videos with PyAV."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    options.setdefault("video_backend", "pyav")
    return LeRobotDataset(repo_id(Path(root)), root=root, **options)


def episode_columns(dataset: Any, episode_index: int, keys: list[str]) -> dict[str, np.ndarray]:
    """One episode's stored columns, exactly (float64 stays float64), (T, ...) per key.

    Read through the opened LeRobotDataset's arrow view: its ``__getitem__`` would turn
    float64 features into float32 tensors.
    """
    ep = dataset.meta.episodes[episode_index]
    lo, hi = int(ep["dataset_from_index"]), int(ep["dataset_to_index"])
    table = dataset.hf_dataset.with_format("arrow")[lo:hi]
    if table["episode_index"].to_pylist() != [episode_index] * (hi - lo):
        raise DatasetRefused(f"rows {lo}:{hi} of {dataset.root} are not episode {episode_index}")
    out = {}
    for key in keys:
        feature = dataset.meta.features[key]
        column = table[key].combine_chunks()
        while pa.types.is_list(column.type) or pa.types.is_fixed_size_list(column.type):
            column = column.flatten()
        flat = np.asarray(column.to_numpy(zero_copy_only=False), dtype=feature["dtype"])
        out[key] = flat.reshape(hi - lo, *feature["shape"])
    return out


def episode_states(dataset: Any, episode_index: int) -> np.ndarray:
    """(T, S) float64 states of one episode, exactly as stored, from an opened LeRobotDataset."""
    return episode_columns(dataset, episode_index, [SIM_STATE_KEY])[SIM_STATE_KEY]


def decode_range(path: Path, start: float, stop: float, fps: float) -> np.ndarray:
    """Frames of a video file whose timestamps lie in ``[start, stop)``, as uint8 RGB.

    LeRobot v3 keeps several episodes in one file; an episode is a time range of it.
    Raises PyAV's ``av.error.FFmpegError`` on a stream that cannot be decoded.
    """
    import av

    half = 0.5 / fps
    frames = []
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            t = float(frame.time)
            if t < start - half:
                continue
            if t >= stop - half:
                break
            frames.append(frame.to_ndarray(format="rgb24"))
    return np.stack(frames) if frames else np.empty((0, 0, 0, 3), np.uint8)


def episode_video(dataset: Any, episode_index: int, key: str) -> np.ndarray:
    """Every frame of one episode's video ``key`` (``observation.images.<camera>``)."""
    meta = dataset.meta.episodes[episode_index]
    path = Path(dataset.root) / dataset.meta.get_video_file_path(episode_index, key)
    start = float(meta[f"videos/{key}/from_timestamp"])
    stop = float(meta[f"videos/{key}/to_timestamp"])
    return decode_range(path, start, stop, float(dataset.meta.fps))
