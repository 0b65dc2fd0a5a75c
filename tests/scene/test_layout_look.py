"""Two env options without tests until issue 18.4: ``layout_seed`` and ``robot_look``."""

import mujoco
import numpy as np
import pytest

from occbench.env import OccEnv
from occbench.init_states import InitStateError
from occbench.scene.render import RenderError

TASK = "scene2_bowl"
CABINET_X = (0.11, 0.13)  # cabinet_region of scene2_bowl, on the table: 2 cm x 2 cm
CABINET_Y = (-0.21, -0.19)


def cabinet_xy(env):
    body = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, "wooden_cabinet_1_main")
    if body < 0:  # the object's root body, whatever its suffix
        names = [env.model.body(i).name for i in range(env.model.nbody)]
        body = names.index(next(n for n in names if n.startswith("wooden_cabinet_1")))
    return env.model.body_pos[body][:2].copy()


def test_layout_seed_moves_the_fixtures_and_is_part_of_the_model():
    envs = {s: OccEnv(TASK, cameras=(), layout_seed=s) for s in (0, 1, 2)}
    again = OccEnv(TASK, cameras=(), layout_seed=1)
    try:
        hashes = {s: e.model_hash for s, e in envs.items()}
        assert len(set(hashes.values())) == 3  # each layout is another model
        assert again.model_hash == hashes[1]  # and the same seed the same model
        xy = {s: cabinet_xy(e) for s, e in envs.items()}
        np.testing.assert_array_equal(cabinet_xy(again), xy[1])
        assert not np.array_equal(xy[0], xy[1])
        # every layout keeps the cabinet inside its 2 cm region (one offset for all)
        offsets = [xy[s] - np.array([np.mean(CABINET_X), np.mean(CABINET_Y)]) for s in xy]
        spread = np.ptp(np.stack(offsets), axis=0)
        assert (spread <= 0.02 + 1e-9).all() and (spread > 0).any()
        # the shipped init states belong to layout 0 only
        envs[0].reset(options={"init_state": 0})
        with pytest.raises(InitStateError, match="made for model"):
            envs[1].reset(options={"init_state": 0})
        # within a layout, reset(seed) is repeatable
        a, _ = envs[2].reset(seed=4)
        s2 = envs[2].get_state()
        envs[2].reset(seed=4)
        np.testing.assert_array_equal(envs[2].get_state(), s2)
    finally:
        for e in (*envs.values(), again):
            e.close()


def test_robot_look_mesh_changes_pixels_not_physics():
    actions = [np.array([0.4, -0.2, 0.3, 0.0, 0.0, 0.1, 1.0])] * 6
    out = {}
    for look in ("simple", "mesh"):
        env = OccEnv(TASK, cameras=("agentview", "wrist"), image_size=96, robot_look=look)
        try:
            obs, _ = env.reset(seed=3)
            for a in actions:
                obs, *_ = env.step(a)
            out[look] = (env.model_hash, env.get_state(), obs)
        finally:
            env.close()
    (h_s, state_s, obs_s), (h_m, state_m, obs_m) = out["simple"], out["mesh"]
    assert h_s == h_m  # the look is drawing only: the same model
    np.testing.assert_array_equal(state_s, state_m)  # and the same physics, bit for bit
    np.testing.assert_array_equal(obs_s["state"], obs_m["state"])
    for cam in ("agentview", "wrist"):
        changed = (obs_s[cam] != obs_m[cam]).any(axis=-1)
        assert changed.sum() > 20, cam  # the robot is drawn otherwise
    # the table and objects far from the robot look the same: the top-left corner of the scene
    corner = (obs_s["agentview"][:12, :12] == obs_m["agentview"][:12, :12]).all()
    assert corner


def test_an_unknown_robot_look_is_refused_with_the_choices():
    env = OccEnv(TASK, cameras=("agentview",), robot_look="shiny")
    try:
        with pytest.raises(RenderError, match=r"robot_look must be one of \['mesh', 'simple'\]"):
            env.reset(seed=0)
    finally:
        env.close()
