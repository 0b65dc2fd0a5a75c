"""Exact replay: restoring each recorded state reproduces the recorded images and success flags."""

import numpy as np
import pytest

from occbench import catalog
from occbench.collect import CollectConfig, collect
from occbench.dataset import sidecar
from occbench.dataset.format import open_lerobot
from occbench.env import OccEnv
from occbench.replay.verify import verify_dataset, verify_episode

TASKS = sorted(catalog.task_files("occlusion-lite"))
DEFAULT = "scene2_bowl"


def record_and_replay(task, root):
    """One scripted episode of ``task``, then every frame replayed from its stored state."""
    env = OccEnv(task, cameras=(), sim_state=True)
    try:
        summary = collect(
            CollectConfig(
                task=task, out=root, device="scripted", episodes=1, view="none", keep_timeouts=True
            ),
            env=env,
        )
        assert summary.kept == 1
        (report,) = verify_dataset(root, env)
    finally:
        env.close()
    record = sidecar.read_episodes(root)[0]
    assert report.frames == record["length"] > 10
    assert report.image_mismatches == ()
    assert report.success_mismatches == ()
    assert report.replayed_success == report.recorded_success == record["success"]
    assert report.ok
    return record


def test_replay_is_exact(tmp_path):
    record = record_and_replay(DEFAULT, tmp_path / "ds")
    assert record["success"] is True and record["frame_success"].endswith("1" * 9)


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_replay_is_exact_for_every_task(task, tmp_path):
    record_and_replay(task, tmp_path / "ds")


def test_replay_notices_a_changed_frame(tmp_path):
    root = tmp_path / "ds"
    env = OccEnv(DEFAULT, cameras=(), sim_state=True)
    try:
        collect(
            CollectConfig(
                task=DEFAULT,
                out=root,
                device="scripted",
                view="none",
                max_steps=6,
                keep_timeouts=True,
            ),
            env=env,
        )
        record = sidecar.read_episodes(root)[0]
        record["frame_sha256"]["wrist"][2] = "0" * 64
        record["frame_success"] = "1" + record["frame_success"][1:]
        report = verify_episode(env, open_lerobot(root), record)
    finally:
        env.close()
    assert report.image_mismatches == ((2, "wrist"),)
    assert report.success_mismatches == (0,)
    assert not report.ok and np.isfinite(report.frames)
