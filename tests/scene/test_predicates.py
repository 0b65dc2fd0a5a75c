"""Each predicate on constructed states, just inside and just outside its threshold."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from occbench.bddl import Predicate
from occbench.env import OccEnv
from occbench.scene.index import TABLE_TOP_Z
from occbench.scene.predicates import Physics, evaluate, holds

SCENE = Path(__file__).parents[1] / "data" / "bddl" / "predicates_scene.bddl"
EPS = 1e-4


@pytest.fixture(scope="module")
def env():
    e = OccEnv(SCENE, cameras=())
    yield e
    e.close()


@pytest.fixture()
def fresh(env):
    env.reset(seed=0)
    return env


def set_pose(env, name, xyz):
    inst = env.scene.index.instance(name)
    env.data.qpos[inst.free_qpos : inst.free_qpos + 7] = [*xyz, 1.0, 0.0, 0.0, 0.0]
    env.data.qvel[inst.free_qvel : inst.free_qvel + 6] = 0.0


def set_joint(env, joint_owner, kind, q, site=None):
    joints = env.scene.index.joints_of(site or joint_owner, kind)
    for j in joints:
        env.data.qpos[j.qpos] = q


def check(env, name, *args):
    mujoco.mj_forward(env.model, env.data)
    return holds(Physics(env.scene.index, env.model, env.data), Predicate(name, args))


def plate_top(env):
    return env.data.xpos[env.scene.index.instance("plate_1").root_body][2] + 0.02


def park(env, name):
    """Move an object out of the way (far off the table, touching nothing)."""
    set_pose(env, name, (0.0, 2.0 + hash(name) % 7, 0.5))


@pytest.mark.parametrize(("offset", "expected"), [(0.0299 - EPS, True), (0.0301, False)])
def test_on_object_centre_distance(fresh, offset, expected):
    x, y, z = fresh.data.xpos[fresh.scene.index.instance("plate_1").root_body]
    set_pose(fresh, "akita_black_bowl_1", (x + offset, y, z + 0.0015))  # slightly into the plate
    assert check(fresh, "On", "akita_black_bowl_1", "plate_1") is expected


def test_on_object_needs_contact_and_height(fresh):
    x, y, z = fresh.data.xpos[fresh.scene.index.instance("plate_1").root_body]
    set_pose(fresh, "akita_black_bowl_1", (x, y, z + 0.05))  # hovering: no contact
    assert check(fresh, "On", "akita_black_bowl_1", "plate_1") is False
    # the plate is not on the bowl even when they touch: z_plate < z_bowl
    set_pose(fresh, "akita_black_bowl_1", (x, y, z + 0.0015))
    assert check(fresh, "On", "akita_black_bowl_1", "plate_1") is True
    assert check(fresh, "On", "plate_1", "akita_black_bowl_1") is False


@pytest.mark.parametrize(("dx", "expected"), [(-EPS, True), (EPS, False)])
def test_on_table_region_edge(fresh, dx, expected):
    # bowl_region spans x in [-0.05, -0.03]; the origin sits 1 mm into the table
    set_pose(fresh, "akita_black_bowl_1", (-0.03 + dx, -0.29, TABLE_TOP_Z - 0.001))
    assert check(fresh, "On", "akita_black_bowl_1", "kitchen_table_bowl_region") is expected


def test_on_table_region_any_of_several_ranges(fresh):
    # plate_region has two ranges; the second one counts too
    set_pose(fresh, "plate_1", (-0.19, 0.09, TABLE_TOP_Z - 0.001))
    assert check(fresh, "On", "plate_1", "kitchen_table_plate_region") is True
    set_pose(fresh, "plate_1", (-0.19, 0.0, TABLE_TOP_Z - 0.001))
    assert check(fresh, "On", "plate_1", "kitchen_table_plate_region") is False


def _site(env, key):
    s = env.scene.index.sites[key].site_id
    mujoco.mj_forward(env.model, env.data)
    return env.data.site_xpos[s].copy(), env.model.site_size[s].copy()


@pytest.mark.parametrize(("dz", "expected"), [(-0.005 + 0.0002, True), (-0.005 - 0.0002, False)])
def test_on_site_lower_height_threshold(fresh, dz, expected):
    # LIBERO: size_z - 0.005 < offset_z < size_z + 0.10; the mug must touch the cabinet
    centre, size = _site(fresh, "wooden_cabinet_1_top_side")
    set_pose(fresh, "white_yellow_mug_1", (centre[0], centre[1], centre[2] + size[2] + dz))
    assert check(fresh, "On", "white_yellow_mug_1", "wooden_cabinet_1_top_side") is expected


@pytest.mark.parametrize(("dx", "expected"), [(-0.001, True), (0.001, False)])
def test_on_site_footprint_edge(fresh, dx, expected):
    centre, size = _site(fresh, "wooden_cabinet_1_top_side")
    s = fresh.scene.index.sites["wooden_cabinet_1_top_side"].site_id
    x_axis = fresh.data.site_xmat[s].reshape(3, 3)[:, 0]  # the site's own x, in the world
    edge = centre + (size[0] + dx) * x_axis
    set_pose(fresh, "white_yellow_mug_1", (edge[0], edge[1], centre[2] + size[2] - 0.001))
    assert check(fresh, "On", "white_yellow_mug_1", "wooden_cabinet_1_top_side") is expected


def test_on_site_needs_contact_with_the_owner(fresh):
    centre, size = _site(fresh, "wooden_cabinet_1_top_side")
    set_pose(fresh, "white_yellow_mug_1", (centre[0], centre[1], centre[2] + size[2] + 0.05))
    assert check(fresh, "On", "white_yellow_mug_1", "wooden_cabinet_1_top_side") is False


@pytest.mark.parametrize(("dz", "expected"), [(-0.0099, True), (-0.0101, False)])
def test_in_site_slack_below(fresh, dz, expected):
    set_joint(fresh, "wooden_cabinet_1", "open", -0.15, site="wooden_cabinet_1_bottom_region")
    centre, size = _site(fresh, "wooden_cabinet_1_bottom_region")
    set_pose(fresh, "akita_black_bowl_1", (centre[0], centre[1], centre[2] - size[2] + dz))
    assert check(fresh, "In", "akita_black_bowl_1", "wooden_cabinet_1_bottom_region") is expected


def test_in_site_moves_with_its_drawer(fresh):
    region = "wooden_cabinet_1_bottom_region"
    (joint,) = fresh.scene.index.joints_of(region, "open")
    q_closed = fresh.data.qpos[joint.qpos]
    centre_closed, _ = _site(fresh, region)
    set_joint(fresh, "wooden_cabinet_1", "open", -0.15, site=region)
    centre_open, _ = _site(fresh, region)
    assert np.linalg.norm(centre_open - centre_closed) == pytest.approx(0.15 + q_closed, abs=1e-9)
    set_pose(fresh, "akita_black_bowl_1", tuple(centre_closed))
    assert check(fresh, "In", "akita_black_bowl_1", "wooden_cabinet_1_bottom_region") is False


@pytest.mark.parametrize(
    ("q", "is_open", "is_closed"),
    [
        (-0.14 - EPS, True, False),
        (-0.14 + EPS, False, False),
        (EPS, False, True),
        (-EPS, False, False),
    ],
)
def test_drawer_thresholds(fresh, q, is_open, is_closed):
    region = "wooden_cabinet_1_bottom_region"
    set_joint(fresh, "wooden_cabinet_1", "open", q, site=region)
    assert check(fresh, "Open", region) is is_open
    assert check(fresh, "Close", region) is is_closed


def test_drawer_region_reads_only_its_own_drawer(fresh):
    set_joint(fresh, "wooden_cabinet_1", "open", 0.001)
    set_joint(fresh, "wooden_cabinet_1", "open", -0.15, site="wooden_cabinet_1_bottom_region")
    assert check(fresh, "Open", "wooden_cabinet_1_bottom_region") is True
    assert check(fresh, "Open", "wooden_cabinet_1_top_region") is False
    assert check(fresh, "Close", "wooden_cabinet_1_top_region") is True
    # on the instance: Open if any drawer is open, Close only if all are closed
    assert check(fresh, "Open", "wooden_cabinet_1") is True
    assert check(fresh, "Close", "wooden_cabinet_1") is False


@pytest.mark.parametrize(
    ("q", "is_open", "is_closed"),
    [
        (-1.3 - EPS, True, False),
        (-1.3 + EPS, False, False),
        (-0.005 + EPS, False, True),
        (-0.005 - EPS, False, False),
    ],
)
def test_microwave_thresholds(fresh, q, is_open, is_closed):
    set_joint(fresh, "microwave_1", "open", q)
    assert check(fresh, "Open", "microwave_1") is is_open
    assert check(fresh, "Close", "microwave_1") is is_closed


@pytest.mark.parametrize(
    ("q", "on", "off"),
    [(0.5, True, False), (0.5 - EPS, False, False), (-EPS, False, True), (0.0, False, False)],
)
def test_stove_thresholds(fresh, q, on, off):
    set_joint(fresh, "flat_stove_1", "turn", q)
    assert check(fresh, "TurnOn", "flat_stove_1") is on
    assert check(fresh, "TurnOff", "flat_stove_1") is off


@pytest.mark.parametrize(("z", "expected"), [(1.0, True), (1.0 - EPS, False)])
def test_up_threshold(fresh, z, expected):
    set_pose(fresh, "white_yellow_mug_1", (0.0, 0.0, z))
    assert check(fresh, "Up", "white_yellow_mug_1") is expected


def test_evaluate_reports_every_subgoal_and_their_conjunction(fresh):
    x, y, z = fresh.data.xpos[fresh.scene.index.instance("plate_1").root_body]
    set_pose(fresh, "akita_black_bowl_1", (x, y, z + 0.0015))
    set_joint(fresh, "flat_stove_1", "turn", 1.0)
    mujoco.mj_forward(fresh.model, fresh.data)
    goal = fresh.problem.goal
    result = evaluate(fresh.scene.index, fresh.model, fresh.data, goal)
    assert result == {
        "success": False,
        "(On akita_black_bowl_1 plate_1)": True,
        "(TurnOff flat_stove_1)": False,
    }
    set_joint(fresh, "flat_stove_1", "turn", -0.005)
    mujoco.mj_forward(fresh.model, fresh.data)
    assert evaluate(fresh.scene.index, fresh.model, fresh.data, goal)["success"] is True


def test_init_predicates_are_realised(env):
    # fixtures are placed when the model is built and are static: no contact with the table
    movable_or_articulation = [
        p
        for p in env.problem.init
        if p.name != "On" or not env.scene.index.instance(p.args[0]).fixture
    ]
    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(10):  # movables start 2 mm up and settle
            env.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
        for p in movable_or_articulation:
            assert check(env, p.name, *p.args), f"seed {seed}: {p} does not hold after reset"
