"""Fixtures drawn per init state: a wide region makes a fixture a mocap body placed at reset."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from occbench.bddl import Region
from occbench.env import OccEnv
from occbench.scene.scene import drawn_region

TASKS = Path(__file__).resolve().parents[2] / "tasks" / "occlusion"
WIDE = "(:ranges ((-0.22 0.20 -0.06 0.30))) (:yaw_rotation ((-1.80 -1.35)))"


def region(ranges, yaws=()):
    return Region("r", "kitchen_table", tuple(ranges), tuple(yaws))


def test_drawn_region_bounds():
    assert not drawn_region(region([(0.0, 0.0, 0.05, 0.05)]))  # 5 cm: fixed, as LIBERO's 1-2 cm
    assert drawn_region(region([(0.0, 0.0, 0.0501, 0.01)]))
    assert drawn_region(region([(0.0, 0.0, 0.01, 0.0501)]))
    five = math.radians(5.0)
    assert not drawn_region(region([(0.0, 0.0, 0.02, 0.02)], [(0.0, five)]))
    assert drawn_region(region([(0.0, 0.0, 0.02, 0.02)], [(0.0, five + 1e-3)]))
    assert drawn_region(region([(0.0, 0.0, 0.02, 0.02), (0.3, 0.3, 0.32, 0.32)]))
    assert drawn_region(region([(0.0, 0.0, 0.02, 0.02)], [(0.0, 0.0), (math.pi, math.pi)]))


def _cabinet_file(tmp_path, ranges):
    text = (TASKS / "scene1_bowl.bddl").read_text()
    line = re.compile(r"^ *\(cabinet_region .*$", re.M)
    path = tmp_path / "scene1_bowl.bddl"
    path.write_text(line.sub(f"    (cabinet_region (:target kitchen_table) {ranges})", text))
    return path


def test_a_wide_fixture_region_draws_the_fixture_at_each_reset(tmp_path):
    env = OccEnv(str(_cabinet_file(tmp_path, WIDE)), cameras=())
    try:
        root = env.scene.index.instance("wooden_cabinet_1").root_body
        assert env.model.body_mocapid[root] >= 0
        model_hash = env.model_hash
        places = []
        for seed in range(6):
            env.reset(seed=seed)
            x, y = env.data.xpos[root][:2]
            rot = env.data.xmat[root].reshape(3, 3)
            places.append((x, y, math.atan2(rot[1, 0], rot[0, 0])))
            assert env.model_hash == model_hash  # the model never changes, only the state
        places = np.array(places)
        # every draw inside the region (the built-in look's origin is the table's centre)
        assert np.all((places[:, 0] >= -0.22) & (places[:, 0] <= -0.06))
        assert np.all((places[:, 1] >= 0.20) & (places[:, 1] <= 0.30))
        assert np.all((places[:, 2] >= -1.80) & (places[:, 2] <= -1.35))
        assert np.ptp(places[:, 0]) > 0.03 and np.ptp(places[:, 2]) > 0.1
        # the place is part of the flattened state: restoring it puts the cabinet back
        env.reset(seed=2)
        state = env.get_state()
        env.reset(seed=4)
        assert not np.allclose(env.data.xpos[root], places[2][:2].tolist() + [0], atol=1e-3)
        env.set_state(state)
        np.testing.assert_allclose(env.data.xpos[root][:2], places[2][:2], atol=1e-12)
    finally:
        env.close()


def test_a_narrow_fixture_region_keeps_the_fixture_in_the_model(tmp_path):
    narrow = "(:ranges ((-0.06 0.27 -0.04 0.29))) (:yaw_rotation ((-1.5707963 -1.5707963)))"
    env = OccEnv(str(_cabinet_file(tmp_path, narrow)), cameras=())
    try:
        root = env.scene.index.instance("wooden_cabinet_1").root_body
        assert env.model.body_mocapid[root] == -1
        env.reset(seed=0)
        first = env.data.xpos[root].copy()
        env.reset(seed=5)
        np.testing.assert_array_equal(env.data.xpos[root], first)
    finally:
        env.close()


@pytest.mark.parametrize("bad", ["(:ranges ((-0.12 0.20 0.02 0.30)))"])
def test_the_drawn_cabinet_stays_put_when_pushed(tmp_path, bad):
    """A drawn fixture is welded like any fixture: the arm pushing into it does not move it."""
    env = OccEnv(str(_cabinet_file(tmp_path, bad)), cameras=())
    try:
        env.reset(seed=1)
        root = env.scene.index.instance("wooden_cabinet_1").root_body
        before = env.data.xpos[root].copy()
        for _ in range(60):  # drive the hand right (+y), into the cabinet
            env.step(np.array([0.0, 1.0, -0.3, 0.0, 0.0, 0.0, -1.0]))
        np.testing.assert_array_equal(env.data.xpos[root], before)
    finally:
        env.close()
