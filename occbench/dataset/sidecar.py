"""occbench's own metadata inside a LeRobot dataset folder: ``meta/occbench/``.

LeRobot's per-episode metadata holds lengths, tasks and statistics; what exact
replay needs lives beside it, one file per fact, each written atomically:

    meta/occbench/dataset.json               what the data is of (DatasetSpec) and versions
    meta/occbench/model_<model hash>.xml     the compiled MuJoCo model the states belong to
    meta/occbench/episodes/episode_NNNNNN.json   per episode: task id, task file sha256,
        init index, seed, success, the sha256 of every frame's images as rendered,
        every frame's success flag and the state after the last action

An episode's file is written only after LeRobot saved the episode, so it is the
mark that the episode is complete.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.atomic import write_atomic
from occbench.dataset.errors import DatasetRefused

SIDECAR = Path("meta") / "occbench"
SPEC_FILE = "dataset.json"
EPISODE_DIR = "episodes"
FORMAT = 1


@dataclass(frozen=True)
class DatasetSpec:
    """What an occbench dataset holds; every episode of it must match.

    Attributes:
        task_id: the task's id.
        task_sha256: sha256 of the task file (its goal decides the success flags).
        model_hash: hash of the compiled model (``OccEnv.model_hash``).
        state_size: length of the flattened MuJoCo state.
        state_spec: the ``mujoco.mjtState`` components the state holds.
        cameras: the cameras recorded, in order.
        image_size: height and width of every image.
        fps: control rate.
        instruction: the task's language instruction (LeRobot's per-frame ``task``).
        conventions: how the images are keyed and oriented (``occbench``: upright,
            ``observation.images.<camera>``; ``libero``: LeRobot's LIBERO layout, see
            ``occbench.dataset.conventions``). ``cameras`` are occbench's names either way,
            and frame hashes are of the upright images as rendered.
    """

    task_id: str
    task_sha256: str
    model_hash: str
    state_size: int
    state_spec: str
    cameras: tuple[str, ...]
    image_size: int
    fps: int
    instruction: str
    conventions: str = "occbench"

    def as_json(self) -> dict[str, Any]:
        """Plain JSON values."""
        return {**asdict(self), "cameras": list(self.cameras)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> DatasetSpec:
        """Back from ``as_json``."""
        names = [k for k in cls.__dataclass_fields__ if k != "conventions"]
        values = {k: data[k] for k in names}
        values["conventions"] = data.get("conventions", "occbench")  # older datasets: occbench's
        return cls(**{**values, "cameras": tuple(data["cameras"])})


def image_sha256(image: np.ndarray) -> str:
    """sha256 of an image's uint8 pixels (row-major H x W x 3)."""
    return hashlib.sha256(np.ascontiguousarray(image, dtype=np.uint8).tobytes()).hexdigest()


def write_spec(root: Path, spec: DatasetSpec, model_xml: str, extra: dict[str, Any]) -> None:
    """The dataset's description and its model, at creation."""
    write_atomic(root / SIDECAR / f"model_{spec.model_hash}.xml", model_xml)
    body = {"format": FORMAT, **spec.as_json(), **extra}
    write_atomic(root / SIDECAR / SPEC_FILE, json.dumps(body, indent=2) + "\n")


def read_spec(root: Path) -> DatasetSpec:
    """The dataset's description, or a refusal saying what is missing."""
    path = root / SIDECAR / SPEC_FILE
    if not path.is_file():
        raise DatasetRefused(
            f"{root} was not written by occbench collect (no {SIDECAR / SPEC_FILE}); "
            "collect into a new --out"
        )
    try:
        return DatasetSpec.from_json(json.loads(path.read_text()))
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetRefused(f"{path}: not an occbench dataset description ({exc})") from None


def check_matches(root: Path, found: DatasetSpec, wanted: DatasetSpec) -> None:
    """Refuse to add episodes of another task, model or recording setup, saying which."""
    if (found.task_id, found.model_hash) != (wanted.task_id, wanted.model_hash):
        why = ""
        if found.task_id == wanted.task_id:
            why = " (the task file, object library or library versions changed since)"
        raise DatasetRefused(
            f"dataset {root} was recorded for task {found.task_id} / model "
            f"{found.model_hash[:12]}, not {wanted.task_id} / model {wanted.model_hash[:12]}"
            f"{why}; collect into another --out"
        )
    if found.task_sha256 != wanted.task_sha256:
        raise DatasetRefused(
            f"dataset {root} was recorded with task file sha256 {found.task_sha256[:12]}, "
            f"but {wanted.task_id}'s file is now {wanted.task_sha256[:12]} (its goal may differ); "
            "collect into another --out"
        )
    for name in ("cameras", "image_size", "conventions", "fps", "state_size", "state_spec"):
        a, b = getattr(found, name), getattr(wanted, name)
        if a != b:
            raise DatasetRefused(
                f"dataset {root} was recorded with {name} {a}, this session has {b}; "
                "use the same settings or collect into another --out"
            )


def episode_path(root: Path, index: int) -> Path:
    """Where an episode's record lives."""
    return root / SIDECAR / EPISODE_DIR / f"episode_{index:06d}.json"


def write_episode(root: Path, record: dict[str, Any]) -> Path:
    """An episode's record (after LeRobot saved the episode)."""
    return write_atomic(episode_path(root, record["episode_index"]), json.dumps(record) + "\n")


def count_episodes(root: Path) -> int:
    """How many episode records there are (without reading them)."""
    return len(list((root / SIDECAR / EPISODE_DIR).glob("episode_*.json")))


def read_episodes(root: Path) -> list[dict[str, Any]]:
    """Every episode's record, by episode index."""
    folder = root / SIDECAR / EPISODE_DIR
    records = [json.loads(p.read_text()) for p in sorted(folder.glob("episode_*.json"))]
    return sorted(records, key=lambda r: r["episode_index"])


def read_model_xml(root: Path, model_hash: str) -> str:
    """The compiled model a dataset's states belong to."""
    return (root / SIDECAR / f"model_{model_hash}.xml").read_text()
