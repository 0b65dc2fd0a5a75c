"""lerobot_env_occbench: ``--env.type=occbench`` for lerobot-eval, under occbench's protocol."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("lerobot_env_occbench", reason="pip install --no-deps -e integrations/...")

from lerobot.envs.utils import NEW_ROLLOUT_OPTION  # noqa: E402
from lerobot_env_occbench.config import OccbenchEnv, task_groups  # noqa: E402
from lerobot_env_occbench.env import ProtocolEnv  # noqa: E402

from occbench import protocol  # noqa: E402
from occbench.catalog import TaskNotFoundError  # noqa: E402
from occbench.dataset.conventions import LIBERO  # noqa: E402
from occbench.env import OccEnv  # noqa: E402
from occbench.eval.runner import read_records  # noqa: E402

TASK = "scene2_bowl"


def test_installing_the_distribution_registers_the_env_type():
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.factory import make_env_config
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()  # what lerobot-eval's main() does before parsing
    assert EnvConfig.get_choice_class("occbench") is OccbenchEnv
    config = make_env_config("occbench", task=TASK, episode_length=5)
    assert (config.type, config.task, config.fps) == ("occbench", TASK, 20)


def test_without_a_policy_the_observation_is_lerobots_libero_layout():
    config = OccbenchEnv(task=TASK)
    inputs = config.inputs()  # pytest's command line has no --policy.path
    assert inputs.conventions == LIBERO
    assert inputs.sources == {
        "observation.images.image": "agentview",
        "observation.images.image2": "wrist",
        "observation.state": "state",
    }
    assert inputs.needs.image_size == 256 and inputs.needs.cameras == ("agentview", "wrist")
    config.describe(inputs)
    assert config.features_map == {
        "action": "action",
        "pixels/image": "observation.images.image",
        "pixels/image2": "observation.images.image2",
        "agent_pos": "observation.state",
    }
    assert config.features["pixels/image"].shape == (256, 256, 3)


def saved_config(folder, state=8, size=64):
    """An ACT config.json with LeRobot's LIBERO keys (no weights: the env reads only this)."""
    from lerobot.configs import FeatureType, PolicyFeature
    from lerobot_tiny import tiny_act_config

    image = PolicyFeature(type=FeatureType.VISUAL, shape=(3, size, size))
    config = tiny_act_config(
        input_features={
            "observation.images.image": image,
            "observation.images.image2": image,
            "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(state,)),
        },
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(7,))},
    )
    config.save_pretrained(folder)
    return folder


def test_the_policys_config_decides_keys_conventions_and_size(tmp_path):
    from occbench.policies.registry import PolicyError

    config = OccbenchEnv(task=TASK, policy_path=str(saved_config(tmp_path / "libero64")))
    inputs = config.inputs()
    assert inputs.conventions == LIBERO and inputs.needs.image_size == 64
    config.describe(inputs)
    assert config.features["pixels/image2"].shape == (64, 64, 3)
    assert config.features_map["pixels/image2"] == "observation.images.image2"
    config = OccbenchEnv(task=TASK, policy_path=str(saved_config(tmp_path / "arm9", state=9)))
    with pytest.raises(PolicyError, match=r"observation.state has shape \(9,\)"):
        config.inputs()


def test_tasks_group_by_suite_and_bad_names_are_refused():
    assert task_groups(f"{TASK},occlusion/{TASK},occlusion-lite/{TASK}") == {
        "occlusion-lite": [TASK],
        "occlusion": [f"occlusion/{TASK}"],
    }
    assert list(task_groups("occlusion-lite")) == ["occlusion-lite"]
    libero = task_groups("libero_10")["libero_10"]  # LIBERO's suites, as occbench runs them
    assert len(libero) == 10 and all(t.startswith("libero_10/") for t in libero)
    with pytest.raises(TaskNotFoundError, match="nope"):
        task_groups("nope")
    with pytest.raises(ValueError, match="--env.conventions='upside'"):
        OccbenchEnv(task=TASK, conventions="upside")


def reference_starts(init_indices, size):
    """What occbench score's episodes start from: the state and the upright images."""
    env = OccEnv(TASK, cameras=("agentview", "wrist"), image_size=size)
    try:
        return [protocol.start_episode(env, seed=i, init_index=i)[0] for i in init_indices]
    finally:
        env.close()


def test_sub_envs_play_the_init_states_in_order_and_stop_at_max_steps(tmp_path):
    config = OccbenchEnv(task=TASK, episode_length=3, conventions="libero", image_size=32)
    config.record_dir = str(tmp_path)
    vec = config.create_envs(n_envs=2)["occlusion-lite"][0]
    try:
        obs, info = vec.reset(seed=[0, 1], options={NEW_ROLLOUT_OPTION: True})
        assert info["init_index"].tolist() == [0, 1]
        ref, ref2 = reference_starts([1, 2], 32)
        np.testing.assert_array_equal(obs["agent_pos"][1], ref["state"])
        # LeRobot's LIBERO orientation: the upright frame mirrored left to right
        np.testing.assert_array_equal(obs["pixels"]["image"][1], ref["agentview"][:, ::-1])
        np.testing.assert_array_equal(obs["pixels"]["image2"][1], ref["wrist"][:, ::-1])
        ends = []
        for _ in range(4):  # one past the end: the autoreset is absorbed, no init state used
            _, _, terminated, truncated, info = vec.step(np.zeros((2, 7), np.float32))
            ends.append((terminated.tolist(), truncated.tolist(), info["steps"].tolist()))
        assert ends[2] == ([False, False], [True, True], [3, 3])
        assert ends[3][2] == [3, 3]
        obs, info = vec.reset(seed=[2, 3], options={NEW_ROLLOUT_OPTION: True})
        assert info["episode"].tolist() == [2, 3] and info["init_index"].tolist() == [2, 3]
        np.testing.assert_array_equal(obs["agent_pos"][0], ref2["state"])
    finally:
        vec.close()
    records = sorted(read_records(tmp_path), key=lambda r: r.episode)
    assert [(r.episode, r.init_index, r.seed, r.steps, r.success) for r in records] == [
        (0, 0, 0, 3, False),
        (1, 1, 1, 3, False),
    ]
    assert len(records[0].extra["final_state"]) == 8


def test_actions_are_clipped_and_counted_and_nan_ends_the_episode(tmp_path):
    config = OccbenchEnv(task=TASK, conventions="occbench", image_size=16)
    env = ProtocolEnv(TASK, config.inputs(), max_steps=5, record_dir=tmp_path)
    try:
        env.reset(seed=0)
        _, _, terminated, truncated, _ = env.step(np.array([2.0, 0, 0, 0, 0, 0, -1.0]))
        assert (terminated, truncated, env.clipped, env.steps) == (False, False, 1, 1)
        _, reward, terminated, _, info = env.step(np.full(7, np.nan))
        assert terminated and reward == 0.0 and not info["is_success"] and env.steps == 1
        with pytest.raises(RuntimeError, match="after the episode ended"):
            env.step(np.zeros(7))
    finally:
        env.close()
    (record,) = read_records(tmp_path)
    assert record.error == "ValueError: policy returned NaN or infinite values"
    assert (record.clipped_actions, record.steps, record.success) == (1, 1, False)


# -- lerobot-eval itself, against occbench score ----------------------------------------------

STEPS = 12


@pytest.fixture(scope="module")
def act_dir(tmp_path_factory):
    from lerobot_tiny import collect_dataset, train_act

    root = tmp_path_factory.mktemp("lerobot_eval")
    return train_act(collect_dataset(root / "bowl"), root / "act")


def quiet_env():
    return {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "HF_HUB_OFFLINE": "1",
        "PYTHONPATH": os.pathsep.join(p for p in sys.path if p),
    }


def adapter_episodes(act_dir, episodes):
    """The adapter's own episodes, in process: each one's final 8-D state."""
    import torch

    from occbench.eval.episode import EpisodeSpec, run_episode
    from occbench.policies.lerobot_adapter import LeRobotPolicy

    torch.set_num_threads(1)
    policy = LeRobotPolicy(LeRobotPolicy.Config(path=act_dir))
    env = OccEnv(TASK, cameras=policy.needs.cameras, image_size=policy.needs.image_size)
    finals = []
    try:
        for i in range(episodes):
            run_episode(env, policy, EpisodeSpec(TASK, i, i, i, STEPS), step_timeout=0)
            finals.append(env.proprio())
    finally:
        env.close()
    return finals


@pytest.mark.slow  # 230 s wall here at load 10 on 2 cores: trains ACT, lerobot-eval, score
def test_lerobot_eval_scores_what_occbench_score_scores(act_dir, tmp_path):
    from occbench.eval.score import score

    records_dir, eval_dir = tmp_path / "records", tmp_path / "eval"
    lerobot_eval = Path(sys.executable).with_name("lerobot-eval")
    cmd = [
        str(lerobot_eval),
        f"--policy.path={act_dir}",
        "--env.type=occbench",
        f"--env.task={TASK}",
        f"--env.episode_length={STEPS}",
        f"--env.record_dir={records_dir}",
        "--eval.n_episodes=2",
        "--eval.batch_size=1",
        "--seed=0",
        f"--output_dir={eval_dir}",
    ]
    done = subprocess.run(cmd, env=quiet_env(), capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    info = json.loads((eval_dir / "eval_info.json").read_text())
    (task_info,) = info["per_task"]
    assert (task_info["task_group"], task_info["task_id"]) == ("occlusion-lite", 0)
    assert info["overall"]["n_episodes"] == 2

    out = tmp_path / "score"
    score("lerobot", policy_args={"path": str(act_dir)}, tasks=[TASK], episodes=2,
          max_steps=STEPS, out=out, progress=False)  # fmt: skip
    theirs = sorted(read_records(records_dir), key=lambda r: r.episode)
    ours = sorted(read_records(out), key=lambda r: r.episode)

    def protocol_of(r):
        return (r.task, r.episode, r.init_index, r.seed, r.success, r.steps, r.subgoals,
                r.error, r.clipped_actions)  # fmt: skip

    assert [protocol_of(r) for r in theirs] == [protocol_of(r) for r in ours]
    assert task_info["metrics"]["successes"] == [r.success for r in ours]
    # the same observations gave the same actions: both episodes end in the same place
    for record, final in zip(theirs, adapter_episodes(act_dir, 2), strict=True):
        np.testing.assert_allclose(record.extra["final_state"], final, rtol=0, atol=1e-9)
