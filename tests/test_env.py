"""The env on every shipped task, determinism, state round trips, cameras, gymnasium."""

import re
from pathlib import Path

import gymnasium
import mujoco
import numpy as np
import pytest

import occbench
from occbench import catalog
from occbench.env import OccEnv
from occbench.suite.check import check_task

TASKS = sorted(catalog.task_files())
# a scene without occluders, for tests that are not about one task
SCENE = str(Path(__file__).parent / "data" / "bddl" / "predicates_scene.bddl")
HOLD = np.array([0, 0, 0, 0, 0, 0, -1.0])


@pytest.mark.parametrize("task", TASKS)
def test_check_task(task):
    check_task(task)


def test_same_seed_same_50_steps():
    actions = np.random.default_rng(7).uniform(-1, 1, size=(50, 7))
    states = []
    for _ in range(2):
        env = OccEnv(SCENE, cameras=())
        env.reset(seed=123)
        for a in actions:
            env.step(a)
        states.append(env.get_state())
        env.close()
    assert np.array_equal(states[0], states[1])


def test_seed_changes_the_layout_of_movables_only():
    env = OccEnv(SCENE, cameras=())
    env.reset(seed=1)
    a = env.data.qpos.copy()
    hash_a = env.model_hash
    env.reset(seed=2)
    b = env.data.qpos.copy()
    env.reset(seed=1)
    c = env.data.qpos.copy()
    env.close()
    assert not np.array_equal(a, b)
    assert np.array_equal(a, c)
    assert env.model_hash == hash_a


def test_init_state_option_restores_exactly():
    env = OccEnv(SCENE, cameras=(), sim_state=True)
    env.reset(seed=5)
    for _ in range(3):
        env.step(HOLD)
    saved = env.get_state()
    env.reset(seed=9)
    assert not np.array_equal(env.get_state(), saved)
    obs, _ = env.reset(seed=0, options={"init_state": saved})
    assert np.array_equal(obs["sim_state"], saved)
    env.init_states = np.stack([saved, saved * 0 + saved])
    obs, _ = env.reset(options={"init_state": 3})  # wraps around
    assert np.array_equal(obs["sim_state"], saved)
    with pytest.raises(ValueError, match="shape"):
        env.set_state(saved[:-1])
    env.close()


def test_cameras_off_renders_nothing():
    env = OccEnv(SCENE, cameras=())
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(HOLD)
    assert set(obs) == {"state"}
    assert env._renderer is None
    env.close()


def test_observation_layout():
    env = OccEnv(SCENE, image_size=64)
    obs, _ = env.reset(seed=0)
    assert obs["agentview"].shape == (64, 64, 3) and obs["agentview"].dtype == np.uint8
    assert obs["wrist"].shape == (64, 64, 3)
    assert obs["state"].shape == (8,)
    site = env.scene.robots[0].eef_site_id["right"]
    np.testing.assert_allclose(obs["state"][:3], env.data.site_xpos[site], atol=1e-9)
    # the Panda's fingers start open: two joint positions of opposite sign
    assert obs["state"][6] > 0.01 and obs["state"][7] < -0.01
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        env.step(np.zeros(6))
    env.close()


def test_images_are_upright_and_cameras_where_the_spec_says():
    """An object's projected centre (from the CameraSpec) is that object in the segmentation."""
    env = OccEnv(SCENE, image_size=128)
    env.reset(seed=0)
    seg = env._renderer.segment(env.data, "agentview", 128)
    spec = env.scene.camera_specs[0]
    index = env.scene.index
    seen = set()
    for inst in index.instances.values():
        top = env.data.xpos[inst.root_body] + np.array([0, 0, 0.005])
        u, v, _ = spec.project(tuple(top), 128, 128)
        if not (0 <= u < 128 and 0 <= v < 128):
            continue
        geom = seg[int(v), int(u)]
        if geom >= 0 and index.geom_owner[geom] == inst.ordinal:
            seen.add(inst.name)
    # the stove is low in the image and the plate near its middle: a flipped image misses both
    assert {"flat_stove_1", "plate_1"} <= seen
    env.close()


def test_gymnasium_make_and_occbench_make():
    env = gymnasium.make(catalog.gym_id(TASKS[0]), cameras=())  # occbench/occlusion.scene1_bowl-v0
    obs, info = env.reset(seed=0)
    assert "success" in info and obs["state"].shape == (8,)
    env.close()
    e2 = occbench.make(SCENE, cameras=())
    assert e2.action_space.shape == (7,) and float(e2.action_space.low[0]) == -1.0
    e2.close()


def test_state_vector_is_mujoco_integration_state():
    env = OccEnv(SCENE, cameras=())
    env.reset(seed=0)
    state = env.get_state()
    assert state.shape == (mujoco.mj_stateSize(env.model, mujoco.mjtState.mjSTATE_INTEGRATION),)
    assert state[0] == env.data.time
    env.close()


def test_robot_contacts_names_what_the_gripper_touches():
    from occbench.suite.check import robot_contacts

    env = OccEnv(SCENE, cameras=())
    env.reset(seed=0)
    assert robot_contacts(env) == set()
    inst = env.scene.index.instance("akita_black_bowl_1")
    grip = env.data.site_xpos[env.scene.robots[0].eef_site_id["right"]]
    env.data.qpos[inst.free_qpos : inst.free_qpos + 3] = grip - [0.0, 0.0, 0.02]
    mujoco.mj_forward(env.model, env.data)
    assert robot_contacts(env) == {"akita_black_bowl_1"}
    env.close()


def test_a_restored_state_renders_the_image_the_step_returned():
    env = OccEnv(SCENE, cameras=("agentview", "wrist"), sim_state=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, *_, info = env.step(rng.uniform(-1, 1, 7))
    env.set_state(obs["sim_state"])
    again = env.render_cameras(("agentview", "wrist"))
    assert np.array_equal(again["agentview"], obs["agentview"])
    assert np.array_equal(again["wrist"], obs["wrist"])
    assert env.evaluate() == info
    np.testing.assert_array_equal(env.proprio(), obs["state"])
    env.close()


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (HOLD + 1j, "the action must be real numbers, got dtype complex128"),
        (np.full(7, np.nan), "the action must be finite numbers, got [nan, nan"),
        (np.array([0, 0, 0, np.inf, 0, 0, -1.0]), "got [0.0, 0.0, 0.0, inf"),
    ],
)
def test_a_complex_or_nan_action_is_refused_not_dropped_or_zeroed(action, message):
    env = OccEnv(SCENE, cameras=())
    env.reset(seed=0)
    before = env.get_state().copy()
    with pytest.raises(ValueError, match=re.escape(message)):
        env.step(action)
    assert np.array_equal(env.get_state(), before)  # refused before the physics moved
    env.close()
