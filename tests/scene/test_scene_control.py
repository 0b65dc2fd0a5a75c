"""The lean control substeps and skipped robosuite outputs change no number of the physics.

Two envs of one task take the same actions: one on robosuite's own path throughout
(``lean_control`` and ``outputs_elsewhere`` off), one on occbench's default. qpos, qvel,
ctrl, success and the stove's glow must be equal bit for bit, step by step, across a
reset (which makes robosuite load fresh controllers, so the lean cache is rebuilt).
"""

import numpy as np
import pytest

from occbench.env import OccEnv
from occbench.libero import assets, data
from occbench.scene.control import LeanControl

ACTIONS = np.clip(np.random.default_rng(7).normal(0.0, 0.7, (36, 7)), -1.0, 1.0)


def _pair(task, **kwargs):
    robosuite_path = OccEnv(task, cameras=(), **kwargs)
    robosuite_path.scene.lean_control = False
    robosuite_path.scene.outputs_elsewhere = False
    return robosuite_path, OccEnv(task, cameras=(), **kwargs)


def _run(env, init=None):
    rows, infos = [], []
    for half in (ACTIONS[:18], ACTIONS[18:]):
        env.reset(seed=3)
        if init is not None:
            env.set_state(init(env))
        for a in half:
            _, reward, _, _, info = env.step(a)
            d = env.data
            rows.append(np.concatenate([d.qpos, d.qvel, d.ctrl, env.model.geom_rgba[:, 3]]))
            infos.append((reward, info))
    return np.array(rows), infos


def _same(task, init=None, **kwargs):
    ref, lean = _pair(task, **kwargs)
    try:
        want, want_info = _run(ref, init)
        got, got_info = _run(lean, init)
        assert ref.scene._lean is None
        assert isinstance(lean.scene._lean, LeanControl)  # the fast path did run
        assert np.array_equal(got, want)
        assert got_info == want_info
        assert np.ptp(want[:, :7], axis=0).max() > 0.05  # the arm really moved
    finally:
        ref.close()
        lean.close()


def test_lean_substeps_are_robosuites_bit_for_bit_on_a_builtin_task():
    _same("scene2_bowl")


@pytest.mark.slow
@pytest.mark.skipif(
    not (assets.available() and data.available()), reason="LIBERO's assets or data missing"
)
def test_lean_substeps_are_robosuites_bit_for_bit_on_libero_kitchen_scene8():
    from occbench.libero.suite import LiberoSuite

    task = "libero_10/KITCHEN_SCENE8_put_both_moka_pots_on_the_stove"
    suite = LiberoSuite("libero_10")

    def init(env):
        return suite.init_states_for(task, env.model, base=env.get_state())[0]

    _same(suite.task_files()[task], init, provider="libero")


def test_fits_refuses_a_controller_it_was_not_written_for():
    env = OccEnv("scene2_bowl", cameras=())
    try:
        env.step(np.zeros(7))
        robot = env.scene.robots[0]
        assert LeanControl.fits(robot, env.scene.sim)
        arm = robot.composite_controller.part_controllers["right"]
        arm.lite_physics = False  # robosuite would then call sim.forward() per substep
        assert not LeanControl.fits(robot, env.scene.sim)
    finally:
        env.close()
