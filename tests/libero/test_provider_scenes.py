"""LIBERO's files build, reset and step in LIBERO's world (objects, arenas, placement)."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from occbench.env import OccEnv
from occbench.libero import assets, data
from occbench.libero.provider import HIDDEN_GROUP
from occbench.libero.suite import MAX_STEPS, LiberoSuite
from occbench.scene import world
from occbench.scene.render import CameraRenderer

pytestmark = pytest.mark.skipif(
    not (assets.available() and data.available()), reason="LIBERO's assets or data missing"
)

# one task per arena, and files that use only categories the built-in library also has
HANDFUL = (
    ("libero_10", "KITCHEN_SCENE8_put_both_moka_pots_on_the_stove", "table"),
    ("libero_90", "KITCHEN_SCENE2_put_the_black_bowl_at_the_back_on_the_plate", "table"),
    ("libero_goal", "open_the_middle_drawer_of_the_cabinet", "table"),
    (
        "libero_90",
        "STUDY_SCENE1_pick_up_the_book_and_place_it_in_the_front_compartment_of_the_caddy",
        "study_table",
    ),
    (
        "libero_90",
        "LIVING_ROOM_SCENE1_pick_up_the_alphabet_soup_and_put_it_in_the_basket",
        "living_room_table",
    ),
    ("libero_object", "pick_up_the_ketchup_and_place_it_in_the_basket", "floor"),
)


def _all_tasks() -> list[tuple[str, str]]:
    if not data.available():
        return []
    return [(s, p.stem) for s in MAX_STEPS for p in data.bddl_files(s)]


def _build_reset_step(suite: str, stem: str, steps: int = 5) -> OccEnv:
    path = next(p for p in data.bddl_files(suite) if p.stem == stem)
    env = OccEnv(path, cameras=(), provider="libero")
    env.reset(seed=0)
    action = np.zeros(7)
    action[6] = -1.0
    for _ in range(steps):
        env.step(action)
    return env


def _movables_rest_on_the_workspace(env: OccEnv) -> None:
    """Every movable object is above the workspace surface and inside the room."""
    top = env.scene.arena_spec.origin[2]
    for name, inst in env.scene.index.instances.items():
        if inst.fixture:
            continue
        x, y, z = env.data.xpos[inst.root_body]
        assert z > top - 0.05, f"{name} fell through the workspace (z={z:.3f}, top={top})"
        assert abs(x) < 1.5 and abs(y) < 1.5, f"{name} left the workspace ({x:.2f}, {y:.2f})"


@pytest.mark.parametrize(("suite", "stem", "workspace"), HANDFUL, ids=[h[1][:40] for h in HANDFUL])
def test_a_handful_build_in_libero_arenas(suite, stem, workspace):
    env = _build_reset_step(suite, stem)
    try:
        assert env.scene.arena_spec.workspace == workspace
        assert env.scene.world.provider == "libero"
        _movables_rest_on_the_workspace(env)
        # LIBERO's collision boxes moved to a hidden group: no agent-view pixel shows one
        m = env.model
        assert (m.geom_group == int(HIDDEN_GROUP)).sum() > 10
        renderer = CameraRenderer(m)
        try:
            ids = renderer.segment(env.data, "agentview", 96)
        finally:
            renderer.close()
        seen = np.unique(ids[ids >= 0])
        assert len(seen) > 10
        for g in seen:  # the robot is drawn by its collision meshes; the scene by visuals only
            body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]) or ""
            if not body.startswith(("robot0_", "gripper0_", "mount0_", "fixed_mount0_")):
                assert m.geom_group[g] == 1, f"geom {g} of {body} (group {m.geom_group[g]})"
    finally:
        env.close()


def test_libero_init_state_rests_on_the_table_after_warm_up():
    suite = LiberoSuite("libero_spatial")
    tid = next(t for t in suite.task_files() if "between_the_plate_and_the_ramekin" in t)
    env = OccEnv(suite.task_files()[tid], cameras=(), provider="libero")
    try:
        states = suite.init_states_for(tid, env.model, base=env.get_state())
        env.reset(seed=0)
        env.set_state(states[0])
        action = np.zeros(7)
        action[6] = -1.0
        for _ in range(20):
            env.step(action)
        bowl = env.scene.index.instance("akita_black_bowl_1")
        z = env.data.xpos[bowl.root_body][2]
        assert 0.88 < z < 0.92  # LIBERO's state holds it 7 cm up; it settles on the table
    finally:
        env.close()


def test_a_builtin_category_file_builds_where_the_builtin_world_could_not():
    env = _build_reset_step("libero_90", "KITCHEN_SCENE1_put_the_black_bowl_on_the_plate")
    try:
        plate = env.scene.index.instance("plate_1")
        region = env.scene.problem.region("kitchen_table_plate_init_region")
        x, y, _ = env.data.xpos[plate.root_body]
        xmin, ymin, xmax, ymax = region.ranges[0]
        assert xmin - 0.02 < x < xmax + 0.02 and ymin - 0.02 < y < ymax + 0.02
    finally:
        env.close()


def test_a_suite_with_a_provider_claims_its_files(monkeypatch, tmp_path):
    class FakeSuite:
        provider = "libero"

        def task_files(self):
            return {"fake/one": Path(path)}

    path = next(iter(data.bddl_files("libero_90")))
    world._suite_providers.cache_clear()
    monkeypatch.setattr(
        world,
        "entry_points",
        lambda group: [type("EP", (), {"load": lambda self: FakeSuite})()],
    )
    try:
        from occbench.bddl import parse_file

        assert world.choose_world(parse_file(path)).provider == "libero"
    finally:
        world._suite_providers.cache_clear()


@pytest.mark.slow
@pytest.mark.parametrize(("suite", "stem"), _all_tasks(), ids=[f"{s}/{t}" for s, t in _all_tasks()])
def test_every_libero_file_builds_resets_and_steps(suite, stem):
    env = _build_reset_step(suite, stem)
    try:
        _movables_rest_on_the_workspace(env)
        assert mujoco.mj_stateSize(env.model, mujoco.mjtState.mjSTATE_INTEGRATION) > 0
    finally:
        env.close()


# LIBERO's own env (bench/libero_ref_worker.py, its fixture draw pinned at the region centre
# and mid-yaw, which is where occbench puts fixtures): body_pos and body_quat after reset
LIBERO_FIXTURES = {
    ("libero_goal", "open_the_middle_drawer_of_the_cabinet"): {
        "wooden_cabinet_1": ((0.03, -0.24, 0.905), (0.0, 0.0, 0.0, 1.0)),
        "flat_stove_1": ((-0.41, 0.21, 0.905), (1.0, 0.0, 0.0, 0.0)),
        "wine_rack_1": ((-0.26, -0.26, 0.92), (0.0, 0.0, 0.0, 1.0)),
    },
    ("libero_90", "KITCHEN_SCENE4_close_the_bottom_drawer_of_the_cabinet"): {
        "white_cabinet_1": ((0.0, 0.3, 0.905), (1.0, 0.0, 0.0, 0.0)),
        "wine_rack_1": ((-0.1, -0.3, 0.92), (0.0, 0.0, 0.0, 1.0)),
    },
}


@pytest.mark.parametrize("key", list(LIBERO_FIXTURES), ids=[k[1][:30] for k in LIBERO_FIXTURES])
def test_fixtures_stand_where_libero_puts_them_at_the_region_centre(key):
    env = _build_reset_step(*key, steps=1)
    try:
        for name, (pos, quat) in LIBERO_FIXTURES[key].items():
            body = env.scene.index.instance(name).root_body
            assert np.allclose(env.data.xpos[body], pos, atol=1e-9), name
            assert np.allclose(env.model.body_quat[body], quat, atol=1e-9), name
    finally:
        env.close()
