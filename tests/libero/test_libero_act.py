"""Issue 13.5: a policy trained on LeRobot's LIBERO layout scores through --policy lerobot."""

import json

import numpy as np
import pytest
import torch
from libero_act import SIZE, train_act, write_dataset

from occbench.dataset.conventions import LIBERO
from occbench.eval.runner import read_records
from occbench.eval.score import score
from occbench.libero import assets, data
from occbench.policies.lerobot_adapter import LeRobotPolicy

torch.set_num_threads(1)

BUILTIN_TASK = "scene2_bowl"


@pytest.fixture(scope="module")
def libero_act(tmp_path_factory):
    root = tmp_path_factory.mktemp("libero_layout")
    return train_act(write_dataset(root / "ds", BUILTIN_TASK), root / "act")


def test_the_dataset_has_lerobots_libero_keys(libero_act):
    config = json.loads((libero_act / "config.json").read_text())
    assert sorted(config["input_features"]) == [
        "observation.images.image", "observation.images.image2", "observation.state"
    ]
    assert config["input_features"]["observation.images.image"]["shape"] == [3, SIZE, SIZE]


def test_the_adapter_feeds_libero_keys_with_liberos_orientation(libero_act, monkeypatch):
    from occbench.env import OccEnv

    policy = LeRobotPolicy(LeRobotPolicy.Config(path=libero_act))
    assert policy.conventions is LIBERO
    assert policy.sources == {
        "observation.images.image": "agentview",
        "observation.images.image2": "wrist",
        "observation.state": "state",
    }
    assert policy.needs.cameras == ("agentview", "wrist") and policy.needs.image_size == SIZE
    seen = {}
    import lerobot.policies.utils as utils

    real = utils.prepare_observation_for_inference
    monkeypatch.setattr(
        utils, "prepare_observation_for_inference",
        lambda frame, *a, **k: seen.update(frame) or real(frame, *a, **k),
    )
    env = OccEnv(BUILTIN_TASK, cameras=("agentview", "wrist"), image_size=SIZE)
    obs, _ = env.reset(seed=0)
    env.close()
    action = policy.act(obs)
    assert action.shape == (7,) and np.all(np.isfinite(action))
    assert np.array_equal(seen["observation.images.image"], obs["agentview"][:, ::-1])
    assert np.array_equal(seen["observation.images.image2"], obs["wrist"][:, ::-1])
    assert not np.array_equal(seen["observation.images.image"], obs["agentview"])


@pytest.mark.slow
def test_score_runs_the_libero_layout_policy_unchanged(libero_act, tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    out = tmp_path / "run"
    summary = score(
        "lerobot", policy_args={"path": str(libero_act)}, tasks=[BUILTIN_TASK],
        episodes=1, max_steps=6, out=out, progress=False,
    )
    (record,) = read_records(out)
    assert (record.task, record.error, record.steps) == (BUILTIN_TASK, None, 6)
    assert summary["tasks"][BUILTIN_TASK]["episodes"] == 1


@pytest.mark.slow
@pytest.mark.skipif(
    not (data.available() and assets.available()), reason="LIBERO data or assets missing"
)
def test_score_runs_it_on_a_libero_task_from_liberos_init_states(libero_act, tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    tid = "libero_goal/put_the_bowl_on_the_plate"
    out = tmp_path / "run"
    summary = score(
        "lerobot", policy_args={"path": str(libero_act)}, tasks=[tid],
        episodes=1, max_steps=4, out=out, progress=False,
    )
    (record,) = read_records(out)
    assert (record.task, record.error, record.steps, record.success) == (tid, None, 4, False)
    assert summary["tasks"][tid]["episodes"] == 1
