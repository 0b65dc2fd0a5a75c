"""Replayed episodes on disk: one small LeRobot dataset per episode, joined at the end.

A worker encodes its episode into its own LeRobot dataset (a fragment) under the
replay's parts folder and writes the fragment's record last, as its mark of being
whole; fragments without the mark are redone. When every episode is done,
LeRobot's own ``aggregate_datasets`` joins the fragments in episode order (videos
by stream copy, no re-encoding) into a staging folder that is renamed into place.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from occbench.atomic import write_atomic
from occbench.dataset.format import ROBOT_TYPE, rgb_encoder
from occbench.replay.render import RenderedEpisode
from occbench.replay.source import LEROBOT_INDEX_KEYS, SourceEpisode

RECORD_FILE = "fragment.json"
PREVIEW_FILE = "preview.png"


def visibility_key(camera: str) -> str:
    """The feature holding a camera's visible fraction of the critical object."""
    return f"observation.visibility.{camera}"


def output_features(
    source_features: dict[str, dict[str, Any]],
    sizes: dict[str, int],
    visibility: tuple[str, ...],
    source_conventions: str = "occbench",
    conventions: str = "occbench",
) -> dict[str, dict[str, Any]]:
    """The features of the new dataset: the source's, the new cameras', the visibilities.

    Every rendered camera is keyed as ``conventions`` names it; a source video of a
    rendered camera (keyed as ``source_conventions`` names it) is replaced by it.
    """
    from occbench.dataset.conventions import get

    before, after = get(source_conventions), get(conventions)
    rendered = {before.dataset_key(cam) for cam in sizes}
    out: dict[str, dict[str, Any]] = {}
    for key, feature in source_features.items():
        if key in LEROBOT_INDEX_KEYS or (key in rendered and feature["dtype"] == "video"):
            continue
        out[key] = {k: v for k, v in feature.items() if k != "info"}
    for cam, size in sizes.items():
        out[after.dataset_key(cam)] = {
            "dtype": "video",
            "shape": (size, size, 3),
            "names": ["height", "width", "channels"],
        }
    for cam in visibility:
        out[visibility_key(cam)] = {"dtype": "float32", "shape": (1,), "names": ["fraction"]}
    return out


def fragment_dir(parts: Path, episode_index: int) -> Path:
    """Where the fragment of a source episode lives."""
    return parts / f"episode_{episode_index:06d}"


def read_fragment_record(folder: Path) -> dict[str, Any] | None:
    """The record of a whole fragment, or None for one that was never finished."""
    path = folder / RECORD_FILE
    return json.loads(path.read_text()) if path.is_file() else None


def write_fragment(
    folder: Path,
    fps: int,
    features: dict[str, dict[str, Any]],
    instruction: str,
    episode: SourceEpisode,
    rendered: RenderedEpisode,
    record: dict[str, Any],
    encoder_threads: int | None = None,
    conventions: str = "occbench",
) -> dict[str, Any]:
    """Encode one replayed episode as a one-episode LeRobot dataset; its record, marked whole.

    ``encoder_threads``: threads per video encoder (None: the codec's default, which
    takes every core; 1 when several workers share the cores). ``conventions``: how the
    images are keyed and oriented (the record's hashes stay those of the upright images).
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from occbench.dataset.conventions import get

    conv = get(conventions)
    keys = {cam: conv.dataset_key(cam) for cam in rendered.images}

    shutil.rmtree(folder, ignore_errors=True)
    ds = LeRobotDataset.create(
        f"occbench/{folder.name}",
        fps=fps,
        features=features,
        root=folder,
        robot_type=ROBOT_TYPE,
        use_videos=True,
        rgb_encoder=rgb_encoder(),
        streaming_encoding=True,
        encoder_queue_maxsize=len(episode) + 1,
        encoder_threads=encoder_threads,
    )
    try:
        for t in range(len(episode)):
            frame: dict[str, Any] = {k: v[t] for k, v in episode.columns.items()}
            for cam, images in rendered.images.items():
                frame[keys[cam]] = conv.present(images[t])
            for cam, seen in rendered.visibility.items():
                frame[visibility_key(cam)] = np.array([seen[t]], dtype=np.float32)
            frame["task"] = instruction
            ds.add_frame(frame)
        ds.save_episode()
    finally:
        ds.finalize()
    write_preview(folder / PREVIEW_FILE, rendered)
    write_atomic(folder / RECORD_FILE, json.dumps(record) + "\n")
    return record


def write_preview(path: Path, rendered: RenderedEpisode) -> Path:
    """A contact sheet of the episode: first, middle and last frame, one column per camera."""
    from occbench.viz import contact_sheet

    n = rendered.frames
    rows = []
    for label, t in (("first", 0), ("middle", n // 2), ("last", n - 1)):
        tiles = []
        for cam, images in rendered.images.items():
            seen = rendered.visibility.get(cam)
            caption = cam if seen is None else f"{cam} {seen[t]:.2f}"
            tiles.append((caption, images[t]))
        rows.append((f"{label} frame ({t})", tiles))
    return contact_sheet(rows, path)


def assemble(fragments: list[Path], staging: Path, repo: str) -> None:
    """Join whole fragments, in order, into a new LeRobot dataset at ``staging``."""
    from lerobot.datasets.aggregate import aggregate_datasets

    shutil.rmtree(staging, ignore_errors=True)
    with contextlib.redirect_stderr(io.StringIO()):  # LeRobot's own progress bars
        aggregate_datasets(
            repo_ids=[f"occbench/{f.name}" for f in fragments],
            aggr_repo_id=repo,
            roots=fragments,
            aggr_root=staging,
        )
