"""The LeRobot adapter: a tiny ACT trained on an occbench dataset, loaded offline and scored."""

import json
import shutil
import socket

import numpy as np
import pytest
import torch
from lerobot_tiny import TASK, collect_dataset, train_act

from occbench.env import OccEnv
from occbench.eval.runner import read_records
from occbench.eval.score import score
from occbench.policies import registry
from occbench.policies.base import Needs
from occbench.policies.lerobot_adapter import LeRobotPolicy
from occbench.policies.registry import PolicyError
from occbench.protocol import EpisodeContext

torch.set_num_threads(1)

LANGUAGE = "put the black bowl on the left plate"


@pytest.fixture(scope="session")
def act_dir(tmp_path_factory):
    """A tiny ACT saved with its processors; its config asks for ImageNet backbone weights."""
    root = tmp_path_factory.mktemp("lerobot")
    out = train_act(collect_dataset(root / "bowl"), root / "act")
    config = json.loads((out / "config.json").read_text())
    config["pretrained_backbone_weights"] = "ResNet18_Weights.IMAGENET1K_V1"  # as ACT ships
    (out / "config.json").write_text(json.dumps(config, indent=2))
    return out


@pytest.fixture
def no_network(monkeypatch, tmp_path):
    """Any connection attempt fails, and torchvision has no cached weights to fall back on."""

    def refuse(*args, **kwargs):
        raise OSError("the network is off in this test")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch_home"))


def edited(act_dir, tmp_path, edit):
    """A copy of the saved policy whose config.json went through ``edit``."""
    out = tmp_path / "edited"
    shutil.copytree(act_dir, out)
    config = json.loads((out / "config.json").read_text())
    edit(config)
    (out / "config.json").write_text(json.dumps(config, indent=2))
    return out


def test_needs_follow_the_saved_input_features(act_dir, no_network):
    policy, _ = registry.build("lerobot", {"path": str(act_dir)})
    assert isinstance(policy, LeRobotPolicy)
    # the dataset keeps the simulator state as `sim_state`: not an input LeRobot trains on
    assert policy.needs == Needs(
        cameras=("agentview", "wrist"), image_size=64, state=True, sim_state=False
    )
    assert policy.sources == {
        "observation.images.agentview": "agentview",
        "observation.images.wrist": "wrist",
        "observation.state": "state",
    }
    assert policy.policy.config.type == "act" and policy.device.type == "cpu"


def test_actions_are_finite_in_range_and_reset_empties_the_queue(act_dir, no_network, monkeypatch):
    policy = LeRobotPolicy(LeRobotPolicy.Config(path=act_dir))
    env = OccEnv(TASK, cameras=policy.needs.cameras, image_size=64, sim_state=True)
    obs, _ = env.reset(seed=0, options={"init_state": 0})
    policy.reset(EpisodeContext(TASK, env.problem, seed=0))
    tasks = []  # the language of each batch the model runs on
    predict = policy.policy.predict_action_chunk
    monkeypatch.setattr(
        policy.policy, "predict_action_chunk", lambda b: tasks.append(b["task"]) or predict(b)
    )
    first, second = policy.act(obs), policy.act(obs)
    actions = [first, second]
    for _ in range(10):  # past the chunk of 10: a second inference
        step_obs, *_ = env.step(actions[-1])
        actions.append(policy.act(step_obs))
    env.close()
    actions = np.stack(actions)
    assert actions.shape == (12, 7) and actions.dtype == np.float64
    assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
    assert not np.allclose(first, second)  # the second is the chunk's next action
    assert tasks == [[LANGUAGE]] * 2  # LeRobot's queue served the other ten actions
    policy.reset(EpisodeContext(TASK, env.problem, seed=0))
    np.testing.assert_allclose(policy.act(obs), first, atol=1e-6)
    assert len(tasks) == 3


def test_instruction_option_replaces_the_task_language(act_dir, no_network):
    policy = LeRobotPolicy(LeRobotPolicy.Config(path=act_dir, instruction="pick up the bowl"))
    policy.reset(EpisodeContext(TASK, OccEnv(TASK, cameras=()).problem))
    assert policy.instruction == "pick up the bowl"


def test_score_runs_the_saved_policy_on_the_task(act_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # the runner's spawned worker
    out = tmp_path / "run"
    summary = score(
        "lerobot",
        policy_args={"path": str(act_dir)},
        tasks=[TASK],
        episodes=2,
        max_steps=12,
        out=out,
        progress=False,
    )
    records = read_records(out)
    assert [(r.task, r.episode, r.error) for r in records] == [(TASK, 0, None), (TASK, 1, None)]
    assert all(r.steps == 12 and not r.success and r.clipped_actions == 0 for r in records)
    assert summary["tasks"][TASK]["episodes"] == 2
    run = json.loads((out / "run.json").read_text())
    policy_info = run["manifest"]["policy"]
    assert (policy_info["name"], policy_info["options"]) == ("lerobot", {"path": str(act_dir)})
    assert policy_info["privileged"] is False
    assert policy_info["inputs"]["cameras"] == ["agentview", "wrist"]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda c: c["input_features"].update(
                {"observation.images.top": {"type": "VISUAL", "shape": [3, 64, 64]}}
            ),
            "the policy needs inputs occbench tasks cannot provide: observation.images.top "
            "(occbench provides observation.images.agentview, observation.images.wrist, "
            "observation.images.ring_<degrees>, observation.images.overhead, "
            "observation.state, observation.sim_state)",
        ),
        (
            lambda c: c["input_features"].update(
                {"observation.environment_state": {"type": "ENV", "shape": [10]}}
            ),
            "the policy needs inputs occbench tasks cannot provide: "
            "observation.environment_state (occbench provides",
        ),
        (
            lambda c: c["output_features"]["action"].update({"shape": [14]}),
            "the policy's action has shape (14,); occbench's is (7,)",
        ),
    ],
    ids=["camera", "environment_state", "action"],
)
def test_a_policy_occbench_cannot_feed_is_refused(act_dir, tmp_path, no_network, edit, message):
    path = edited(act_dir, tmp_path, edit)
    with pytest.raises(PolicyError) as refused:
        registry.build("lerobot", {"path": str(path)})
    assert str(refused.value).startswith(f"{path}: {message}")
    assert "\n" not in str(refused.value)


def test_a_folder_without_processors_is_refused(act_dir, tmp_path):
    path = tmp_path / "bare"
    path.mkdir()
    for name in ("config.json", "model.safetensors"):
        shutil.copy(act_dir / name, path / name)
    with pytest.raises(PolicyError) as refused:
        registry.build("lerobot", {"path": str(path)})
    assert str(refused.value) == (
        f"{path}: no policy_preprocessor.json, policy_postprocessor.json; save the processors "
        "beside the policy (preprocessor.save_pretrained(path), "
        "postprocessor.save_pretrained(path))"
    )
    with pytest.raises(PolicyError, match="needs --policy-arg path=PRETRAINED_DIR"):
        registry.build("lerobot", {})
