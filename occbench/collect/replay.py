"""Exact replay of a recorded dataset: restore each state, re-render, compare with the record.

For every frame: set the stored float64 state (read through LeRobot's own dataset),
render the cameras and compare the sha256 of each image with the one taken when the
frame was rendered during collection (the mp4 is lossy, the hashes are not), and
compare ``evaluate()["success"]`` with the recorded flag; finally restore the state
after the last action and compare the episode's success. No physics is stepped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.collect import sidecar
from occbench.collect.dataset import episode_states, open_lerobot
from occbench.collect.errors import DatasetRefused
from occbench.env import OccEnv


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


def env_for(spec: sidecar.DatasetSpec) -> OccEnv:
    """An env that renders what the dataset recorded."""
    return OccEnv(spec.task_id, cameras=spec.cameras, image_size=spec.image_size, sim_state=True)


def verify_episode(env: OccEnv, dataset: Any, record: dict[str, Any]) -> ReplayReport:
    """Replay one episode of an opened LeRobotDataset against its occbench record."""
    index = int(record["episode_index"])
    if env.model_hash != record["model_hash"]:
        raise DatasetRefused(
            f"episode {index} was recorded on model {record['model_hash'][:12]}, "
            f"this env is model {env.model_hash[:12]}"
        )
    states = episode_states(dataset, index)
    cameras = tuple(record["frame_sha256"])
    if len(states) != record["length"]:
        raise DatasetRefused(
            f"episode {index}: {len(states)} states stored, the record says {record['length']}"
        )
    images: list[tuple[int, str]] = []
    flags: list[int] = []
    for t, state in enumerate(states):
        env.set_state(state)
        rendered = env.render_cameras(cameras)
        for cam in cameras:
            if sidecar.image_sha256(rendered[cam]) != record["frame_sha256"][cam][t]:
                images.append((t, cam))
        if env.evaluate()["success"] != (record["frame_success"][t] == "1"):
            flags.append(t)
    env.set_state(np.asarray(record["final_state"], dtype=np.float64))
    final = bool(env.evaluate()["success"])
    return ReplayReport(
        index, len(states), tuple(images), tuple(flags), bool(record["success"]), final
    )


def verify_dataset(root: str | Path, env: OccEnv | None = None) -> list[ReplayReport]:
    """Replay every episode of a dataset folder (an env is built when none is given)."""
    root = Path(root)
    spec = sidecar.read_spec(root)
    dataset = open_lerobot(root)
    own = env is None
    env = env or env_for(spec)
    try:
        return [verify_episode(env, dataset, r) for r in sidecar.read_episodes(root)]
    finally:
        if own:
            env.close()
