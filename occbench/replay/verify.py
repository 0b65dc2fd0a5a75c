"""Exact replay of a recorded dataset: restore each state, re-render, compare with the record.

For every frame: set the stored float64 state (read through LeRobot's own dataset),
render the cameras and compare the sha256 of each image with the one taken when the
frame was rendered during collection (the mp4 is lossy, the hashes are not), and
compare ``evaluate()["success"]`` with the recorded flag; finally restore the state
after the last action and compare the episode's success. No physics is stepped.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occbench.dataset import sidecar
from occbench.dataset.errors import DatasetRefused
from occbench.dataset.format import episode_states, open_lerobot
from occbench.env import OccEnv
from occbench.scene.cameras import CameraSpec


@dataclass(frozen=True)
class ReplayReport:
    """How one episode replayed.

    Attributes:
        episode_index: the episode.
        frames: frames replayed.
        image_mismatches: (frame, camera) pairs whose re-rendered image differs.
        success_mismatches: frames whose success flag differs.
        recorded_success: the episode's success as recorded.
        replayed_success: the success at the restored state after the last action.
    """

    episode_index: int
    frames: int
    image_mismatches: tuple[tuple[int, str], ...]
    success_mismatches: tuple[int, ...]
    recorded_success: bool
    replayed_success: bool

    @property
    def ok(self) -> bool:
        """Every image, every flag and the episode's success reproduced."""
        return (
            not self.image_mismatches
            and not self.success_mismatches
            and self.recorded_success == self.replayed_success
        )


def extra_cameras(root: Path) -> tuple[tuple[CameraSpec, ...], dict[str, int]]:
    """The cameras a ring replay added to a dataset, and every camera's image size."""
    path = Path(root) / sidecar.SIDECAR / "replay.json"
    if not path.is_file():
        return (), {}
    info = json.loads(path.read_text())
    specs = tuple(
        CameraSpec(**{k: tuple(v) if isinstance(v, list) else v for k, v in c.items()})
        for c in info.get("extra_cameras", [])
    )
    return specs, {k: int(v) for k, v in info.get("sizes", {}).items()}


def env_for(spec: sidecar.DatasetSpec, extra: tuple[CameraSpec, ...] = ()) -> OccEnv:
    """An env that renders what the dataset recorded (and the cameras a replay added)."""
    return OccEnv(
        spec.task_id,
        cameras=spec.cameras,
        image_size=spec.image_size,
        sim_state=True,
        extra_cameras=extra,
    )


def verify_episode(
    env: OccEnv, dataset: Any, record: dict[str, Any], sizes: dict[str, int] | None = None
) -> ReplayReport:
    """Replay one episode of an opened LeRobotDataset against its occbench record.

    ``sizes``: camera -> image size (default: the env's size for every recorded camera).
    """
    from occbench.replay.render import RenderPlan, render_episode

    index = int(record["episode_index"])
    if env.model_hash != record["model_hash"]:
        raise DatasetRefused(
            f"episode {index} was recorded on model {record['model_hash'][:12]}, "
            f"this env is model {env.model_hash[:12]}"
        )
    states = episode_states(dataset, index)
    if len(states) != record["length"]:
        raise DatasetRefused(
            f"episode {index}: {len(states)} states stored, the record says {record['length']}"
        )
    sizes = sizes or {}
    plan = RenderPlan({c: sizes.get(c, env.image_size) for c in record["frame_sha256"]})
    out = render_episode(env, states, record, plan)
    return ReplayReport(
        index,
        len(states),
        tuple(out.image_mismatches),
        tuple(out.success_mismatches),
        out.recorded_success,
        out.replayed_success,
    )


def verify_dataset(root: str | Path, env: OccEnv | None = None) -> list[ReplayReport]:
    """Replay every episode of a dataset folder (an env is built when none is given)."""
    root = Path(root)
    spec = sidecar.read_spec(root)
    extra, sizes = extra_cameras(root)
    dataset = open_lerobot(root)
    own = env is None
    env = env or env_for(spec, extra)
    try:
        return [verify_episode(env, dataset, r, sizes) for r in sidecar.read_episodes(root)]
    finally:
        if own:
            env.close()
