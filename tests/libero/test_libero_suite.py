from importlib import metadata

import numpy as np
import pytest

from occbench.libero import data
from occbench.libero.suite import LiberoSuite, libero_10, libero_spatial

needs_data = pytest.mark.skipif(not data.available(), reason="hf-libero wheel not cached")


def test_the_five_suites_are_registered_as_entry_points():
    eps = {ep.name: ep.value for ep in metadata.entry_points(group="occbench.task_suites")}
    for name in data.SUITES:
        assert eps.get(name) == f"occbench.libero.suite:{name}"


def test_suites_claim_their_files_for_the_libero_world():
    assert libero_spatial().provider == "libero"


def test_unknown_suite_is_refused():
    with pytest.raises(data.LiberoDataError, match="unknown LIBERO suite 'libero_11'"):
        LiberoSuite("libero_11")


@needs_data
@pytest.mark.parametrize(
    ("suite", "count", "steps"),
    [("libero_spatial", 10, 280), ("libero_object", 10, 280), ("libero_goal", 10, 300),
     ("libero_10", 10, 520), ("libero_90", 90, 400)],
)
def test_each_suite_lists_its_tasks_with_liberos_step_budget(suite, count, steps):
    s = LiberoSuite(suite)
    files = s.task_files()
    assert len(files) == count and list(files) == sorted(files)
    first = next(iter(files))
    assert first.startswith(f"{suite}/") and files[first].name == first.split("/")[1] + ".bddl"
    assert s.max_steps(first) == steps
    assert s.init_state_file(first).name == first.split("/")[1] + ".pruned_init"


@needs_data
def test_raw_init_states_are_liberos_fifty():
    s = libero_spatial()
    tid = "libero_spatial/pick_up_the_black_bowl_next_to_the_plate_and_place_it_on_the_plate"
    states = s.raw_init_states(tid)
    assert states.shape[0] == 50 and states.dtype == np.float64
    assert np.all(states[:, 0] == states[0, 0])  # LIBERO stores them at one sim time


@needs_data
def test_a_task_of_another_suite_is_refused():
    with pytest.raises(data.LiberoDataError, match="is not a task of libero_10"):
        libero_10().max_steps("libero_spatial/anything")


# LIBERO's own model of this task (rpent-libero 0.2.0 on robosuite 1.5.2, measured by
# bench/libero_compare.py --joints): joints in qpos order, with their qpos addresses
GOAL_TASK = "libero_goal/put_the_bowl_on_the_plate"
GOAL_LAYOUT = [
    *((f"robot0_joint{i}", i - 1) for i in range(1, 8)),
    ("gripper0_right_finger_joint1", 7), ("gripper0_right_finger_joint2", 8),
    ("akita_black_bowl_1_joint0", 9), ("cream_cheese_1_joint0", 16),
    ("wine_bottle_1_joint0", 23), ("plate_1_joint0", 30),
    ("wooden_cabinet_1_top_level", 37), ("wooden_cabinet_1_middle_level", 38),
    ("wooden_cabinet_1_bottom_level", 39), ("flat_stove_1_button", 40),
]


@needs_data
def test_init_states_land_in_occbenchs_model_by_joint_name():
    from occbench.libero import assets

    if not assets.available():
        pytest.skip("LIBERO assets not installed")
    from occbench.env import OccEnv
    from occbench.libero.suite import libero_goal

    suite = libero_goal()
    env = OccEnv(suite.task_files()[GOAL_TASK], cameras=())
    smap = suite.state_map(GOAL_TASK, env.model)
    assert [(n, q) for n, q, _ in smap.qpos_layout(env.model)] == GOAL_LAYOUT
    raw = suite.raw_init_states(GOAL_TASK)
    assert raw.shape == (50, 79) == (50, smap.source_size)
    env.reset(seed=0)
    states = suite.init_states_for(GOAL_TASK, env.model, base=env.get_state())
    env.set_state(states[3])
    nq = 41
    for name, adr in GOAL_LAYOUT:
        j = env.model.joint(name)
        width = 7 if name.endswith("_joint0") else 1
        got = env.data.qpos[j.qposadr[0] : j.qposadr[0] + width]
        np.testing.assert_array_equal(got, raw[3, 1 + adr : 1 + adr + width], err_msg=name)
    bowl = env.model.joint("akita_black_bowl_1_joint0")
    np.testing.assert_array_equal(env.data.qvel[bowl.dofadr[0] : bowl.dofadr[0] + 6],
                                  raw[3, 1 + nq + 9 : 1 + nq + 15])
    assert env.data.time == raw[3, 0]
    env.close()


@needs_data
def test_the_catalog_finds_libero_tasks_and_their_init_states():
    from occbench import catalog
    from occbench.libero import assets

    if not assets.available():
        pytest.skip("LIBERO assets not installed")
    from occbench.env import OccEnv

    assert catalog.max_steps(GOAL_TASK) == 300
    assert catalog.init_state_file(GOAL_TASK).name == "put_the_bowl_on_the_plate.pruned_init"
    assert libero_10().count_init_states(next(iter(libero_10().task_files()))) == 50
    env = OccEnv(GOAL_TASK, cameras=())
    env.reset(seed=0, options={"init_state": 7})
    raw = LiberoSuite("libero_goal").raw_init_states(GOAL_TASK)
    bowl = env.model.joint("akita_black_bowl_1_joint0").qposadr[0]
    np.testing.assert_array_equal(env.data.qpos[bowl : bowl + 7], raw[7, 10:17])
    env.close()
