"""LIBERO's flattened states land on the right joints of a model that orders them otherwise."""

import mujoco
import numpy as np
import pytest

from occbench.bddl import parse_string as parse
from occbench.libero.state_map import (
    STATE_SPEC,
    StateMap,
    StateMapError,
    default_state,
    instance_order,
    libero_joint_order,
    occbench_joint_name,
)

BDDL = """(define (problem LIBERO_Kitchen_Tabletop_Manipulation)
  (:domain robosuite)
  (:language put the bowl on the plate)
  (:regions)
  (:fixtures
    kitchen_table - kitchen_table
    wooden_cabinet_1 - wooden_cabinet
    flat_stove_1 - flat_stove
  )
  (:objects
    plate_1 - plate
    akita_black_bowl_1 akita_black_bowl_2 - akita_black_bowl
    cookies_1 - cookies
  )
  (:obj_of_interest akita_black_bowl_1)
  (:init)
  (:goal (And (On akita_black_bowl_1 plate_1)))
)
"""

# occbench's model lists fixtures first and bowls out of order: LIBERO's states must still
# land by name
MJCF = """<mujoco><worldbody>
  <body name="wooden_cabinet_1_main">
    <body><joint name="wooden_cabinet_1_top_level" type="slide"/><geom size=".1"/></body>
    <body><joint name="wooden_cabinet_1_bottom_level" type="slide"/><geom size=".1"/></body>
  </body>
  <body name="flat_stove_1_main"><joint name="flat_stove_1_button" type="hinge"/>
    <geom size=".1"/></body>
  <body name="akita_black_bowl_2_main"><freejoint name="akita_black_bowl_2_joint0"/>
    <geom size=".1"/></body>
  <body name="robot0_base">
    <body><joint name="robot0_joint1"/><geom size=".1"/>
    <body><joint name="robot0_joint2"/><geom size=".1"/>
      <body><joint name="gripper0_right_finger_joint1" type="slide"/><geom size=".1"/></body>
      <body><joint name="gripper0_right_finger_joint2" type="slide"/><geom size=".1"/></body>
    </body></body>
  </body>
  <body name="cookies_1_main"><freejoint name="cookies_1_joint0"/><geom size=".1"/></body>
  <body name="akita_black_bowl_1_main"><freejoint name="akita_black_bowl_1_joint0"/>
    <geom size=".1"/></body>
  <body name="plate_1_main"><freejoint name="plate_1_joint0"/><geom size=".1"/></body>
</worldbody>
<actuator><motor joint="robot0_joint1"/></actuator></mujoco>"""

LIBERO_ORDER = [
    "robot0_joint1", "robot0_joint2",
    "gripper0_right_finger_joint1", "gripper0_right_finger_joint2",
    "plate_1_joint0", "akita_black_bowl_1_joint0", "akita_black_bowl_2_joint0",
    "cookies_1_joint0",
    "wooden_cabinet_1_top_level", "wooden_cabinet_1_bottom_level", "flat_stove_1_button",
]
QPOS = {"free": 7, "slide": 1, "hinge": 1}
QVEL = {"free": 6, "slide": 1, "hinge": 1}


def _kind(name):
    if name.endswith("_joint0"):
        return "free"
    return "hinge" if name.startswith("robot0_") or name.endswith("button") else "slide"


def _libero_state(time=0.5):
    """A state in LIBERO's layout whose every entry says which joint and slot it is."""
    qpos, qvel, tags = [], [], {}
    for k, name in enumerate(LIBERO_ORDER, start=1):
        q = [100 * k + i for i in range(QPOS[_kind(name)])]
        v = [-(100 * k + i) for i in range(QVEL[_kind(name)])]
        tags[name] = (q, v)
        qpos += q
        qvel += v
    return np.array([time, *qpos, *qvel], dtype=np.float64), tags


@pytest.fixture
def problem():
    return parse(BDDL)


@pytest.fixture
def model():
    return mujoco.MjModel.from_xml_string(MJCF)


def test_instance_order_is_objects_by_category_then_fixtures(problem):
    assert instance_order(problem) == [
        "plate_1", "akita_black_bowl_1", "akita_black_bowl_2", "cookies_1",
        "kitchen_table", "wooden_cabinet_1", "flat_stove_1",
    ]


def test_joint_order_follows_libero_not_the_model(problem, model):
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    order, extra = libero_joint_order(problem, names)
    assert order == LIBERO_ORDER and extra == []


def test_states_land_on_each_joint_by_name(problem, model):
    state, tags = _libero_state()
    smap = StateMap.build(problem, model)
    assert smap.source_size == len(state) == 1 + (2 + 2 + 4 * 7 + 3) + (2 + 2 + 4 * 6 + 3)
    base = default_state(model)
    base_data = mujoco.MjData(model)
    mujoco.mj_setState(model, base_data, base, STATE_SPEC)
    out = smap.apply(np.stack([state, state]), base)
    assert out.shape == (2, mujoco.mj_stateSize(model, STATE_SPEC))
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, out[1], STATE_SPEC)
    assert data.time == 0.5
    for name, (q, v) in tags.items():
        j = model.joint(name)
        nq, nv = len(q), len(v)
        assert data.qpos[j.qposadr[0] : j.qposadr[0] + nq].tolist() == q, name
        assert data.qvel[j.dofadr[0] : j.dofadr[0] + nv].tolist() == v, name
    assert np.array_equal(data.ctrl, base_data.ctrl)  # fields beyond time/qpos/qvel: the base's


def test_a_state_of_the_wrong_size_names_both_sizes(problem, model):
    state, _ = _libero_state()
    smap = StateMap.build(problem, model)
    msg = rf"f.pruned_init: states of shape \(1, 66\).*size {len(state)} "
    with pytest.raises(StateMapError, match=msg):
        smap.apply(state[None, :-1], default_state(model), origin="f.pruned_init")


def test_joints_of_no_declared_instance_are_reported(problem):
    m = mujoco.MjModel.from_xml_string(MJCF.replace("cookies_1", "mystery_1"))
    smap = StateMap.build(problem, m)
    assert smap.unmapped == ("mystery_1_joint0",)
    assert "mystery_1_joint0" not in smap.joints


def test_robosuite_14_gripper_names_translate():
    assert occbench_joint_name("gripper0_finger_joint2") == "gripper0_right_finger_joint2"
    assert occbench_joint_name("plate_1_joint0") == "plate_1_joint0"
