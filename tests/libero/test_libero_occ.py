"""LIBERO-Occ's files, read from a user's checkout: they build, restore their own init
states and step in LIBERO's world, and name their suite, budget and provider."""

from pathlib import Path

import mujoco
import numpy as np
import pytest
from libero_occ_data import occ_file

from occbench import catalog, protocol
from occbench.env import OccEnv
from occbench.libero import dialect
from occbench.libero.init_file import load_init_states
from occbench.libero.suite import LiberoSuite, base_suite

FRIDGE = ("libero_object_occluded", "pick_up_the_bbq_sauce_and_place_it_in_the_basket")
"""A short_fridge fixture: its XML holds a ``<region>`` (not MJCF) that MuJoCo refused."""
MOVABLE_CABINET = ("libero_object_occluded", "pick_up_the_alphabet_soup_and_place_it_in_the_basket")
"""A white_cabinet among the :objects (free joint after its drawer slides): it crashed."""
GOAL = ("libero_goal_occluded", "put_the_bowl_on_the_plate")


def test_a_file_in_libero_layout_is_a_task_of_its_checkout() -> None:
    path = occ_file(*GOAL)
    suite, task_id = catalog.find_task(path)
    assert isinstance(suite, LiberoSuite)
    assert task_id == "libero_goal_occluded/put_the_bowl_on_the_plate"
    assert suite.root == path.parents[2].resolve()
    assert suite.max_steps(task_id) == 300  # LIBERO-Goal's
    assert catalog.provider_of(path) == "libero"
    init = suite.init_state_file(task_id)
    assert init == path.parents[2].resolve() / "init_files" / "libero_goal_occluded" / (
        "put_the_bowl_on_the_plate.pruned_init"
    )  # under the suite's root, which is resolved (CI's checkout is reached by a link)
    assert catalog.load(path).language == "put the bowl on the plate"
    assert suite.provenance()["libero_data_root"] == str(path.parents[2].resolve())


def test_dialect_suites_extend_libero_suites_by_name() -> None:
    assert base_suite("libero_10_occluded") == "libero_10"
    assert base_suite("libero_goal") == "libero_goal"
    assert base_suite("libero_100") is None
    assert base_suite("my_suite") is None


def test_a_file_outside_the_layout_is_not_claimed(tmp_path: Path) -> None:
    (tmp_path / "bddl_files" / "s").mkdir(parents=True)
    lone = tmp_path / "bddl_files" / "s" / "t.bddl"
    lone.write_text("")
    assert LiberoSuite.suite_for_file(lone) is None  # no init_files/s/ beside it
    (tmp_path / "init_files" / "s").mkdir(parents=True)
    suite, task_id = LiberoSuite.suite_for_file(lone)
    assert (suite.name, task_id) == ("s", "s/t")
    assert LiberoSuite.suite_for_file(tmp_path / "t.bddl") is None


def test_occ_env_var_names_the_checkout_or_its_assets(monkeypatch, tmp_path: Path) -> None:
    occ_file(*GOAL)
    from libero_occ_data import CHECKOUT, DATA

    monkeypatch.setenv(dialect.OCC_ENV_VAR, str(CHECKOUT))
    s = dialect.libero_goal_occluded()
    assert s.root == DATA.resolve()
    assert len(s.task_files()) == 10
    monkeypatch.setenv(dialect.OCC_ENV_VAR, str(tmp_path))
    with pytest.raises(dialect.LiberoDataError, match="holds no bddl_files/ and init_files/"):
        dialect.libero_goal_occluded()
    monkeypatch.delenv(dialect.OCC_ENV_VAR)
    with pytest.raises(dialect.LiberoDataError, match="set OCCBENCH_LIBERO_OCC"):
        dialect.libero_goal_occluded()


def _restore_and_step(path: Path, index: int = 0) -> OccEnv:
    env = OccEnv(path, cameras=())
    env.reset(seed=0, options={"init_state": index})
    return env


def _assert_state_restored(env: OccEnv, path: Path, index: int = 0) -> None:
    """The env's qpos after restoring LIBERO's state ``index`` is that state's, joint by joint."""
    raw = load_init_states(Path(str(env.task)).parents[2] / "init_files" / path.parent.name
                           / f"{path.stem}.pruned_init")[index]  # fmt: skip
    smap = env.scene and LiberoSuite(path.parent.name, root=path.parents[2]).state_map(
        f"{path.parent.name}/{path.stem}", env.model
    )
    for name, q, _ in smap.qpos_layout(env.model):
        j = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        adr, width = int(env.model.jnt_qposadr[j]), {0: 7, 1: 4}.get(int(env.model.jnt_type[j]), 1)
        np.testing.assert_array_equal(env.data.qpos[adr : adr + width], raw[1 + q : 1 + q + width])


@pytest.mark.slow
def test_short_fridge_file_builds_restores_and_steps() -> None:
    path = occ_file(*FRIDGE)
    env = _restore_and_step(path, 3)
    try:
        fridge = env.scene.index.instance("short_fridge_1")
        assert fridge.fixture and fridge.category == "short_fridge"
        _assert_state_restored(env, path, 3)
        for _ in range(10):
            _, _, _, _, info = env.step(protocol.WARMUP_ACTION)
        assert info["success"] is False
        assert np.isfinite(env.data.qpos).all()
    finally:
        env.close()


@pytest.mark.slow
def test_movable_white_cabinet_gets_its_free_joint_and_init_state() -> None:
    path = occ_file(*MOVABLE_CABINET)
    env = _restore_and_step(path, 0)
    try:
        cab = env.scene.index.instance("white_cabinet_1")
        assert not cab.fixture
        j = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_JOINT, "white_cabinet_1_joint0")
        assert cab.free_qpos == env.model.jnt_qposadr[j]  # not the first drawer slide's
        _assert_state_restored(env, path, 0)
        quat = env.data.qpos[cab.free_qpos + 3 : cab.free_qpos + 7]
        assert abs(np.linalg.norm(quat) - 1.0) < 1e-6
        for _ in range(10):
            env.step(protocol.WARMUP_ACTION)
        assert np.isfinite(env.data.qpos).all()
    finally:
        env.close()


def _unbuildable(tmp_path: Path) -> tuple[Path, int]:
    """A LIBERO-Occ file in LIBERO's layout whose basket is of a category no provider has."""
    src = occ_file(*GOAL)
    text = src.read_text().replace("- flat_stove", "- flying_saucer", 1)
    folder = tmp_path / "bddl_files" / "libero_goal_occluded"
    folder.mkdir(parents=True)
    (tmp_path / "init_files" / "libero_goal_occluded").mkdir(parents=True)
    init = src.parents[2] / "init_files" / "libero_goal_occluded" / f"{src.stem}.pruned_init"
    (tmp_path / "init_files" / "libero_goal_occluded" / init.name).write_bytes(init.read_bytes())
    path = folder / src.name
    path.write_text(text)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "- flying_saucer" in t)
    return path, line


def test_check_names_the_file_and_line_of_an_unknown_category(tmp_path: Path) -> None:
    from occbench.suite.check import check

    path, line = _unbuildable(tmp_path)
    report = check(str(path))
    assert len(report.errors) == 1
    assert report.errors[0].startswith(f"{path}:{line}:")
    assert "unknown object category 'flying_saucer'" in report.errors[0]


@pytest.mark.parametrize("command", ["certify", "score"])
def test_certify_and_score_say_one_line_for_a_file_they_cannot_build(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from occbench.cli import main

    path, line = _unbuildable(tmp_path)
    argv = {
        "certify": ["certify", str(path), "--states", "1"],
        "score": ["score", "--policy", "noop", "--tasks", str(path), "--episodes", "1",
                  "--out", str(tmp_path / "run")],
    }[command]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"{path}:{line}:") and "flying_saucer" in err[0]
    assert not (tmp_path / "run" / "episodes.jsonl").exists()


@pytest.mark.slow
def test_classes_only_the_asset_wheels_carry_build_open_and_turn(tmp_path: Path) -> None:
    """yellow_cabinet, yellow_stove, red_cream_cheese: no LIBERO class, files in the wheels."""
    src = occ_file("libero_goal_occluded", "open_the_middle_drawer_of_the_cabinet")
    text = src.read_text()
    for old, new in (("wooden_cabinet", "yellow_cabinet"), ("flat_stove", "yellow_stove"),
                     ("- cream_cheese", "- red_cream_cheese")):  # fmt: skip
        text = text.replace(old, new)
    path = tmp_path / "variants.bddl"
    path.write_text(text)
    env = OccEnv(path, cameras=(), provider="libero")
    try:
        env.reset(seed=0)
        index = env.scene.index
        assert index.instance("yellow_cabinet_1").category == "yellow_cabinet"
        assert index.instance("cream_cheese_1").category == "red_cream_cheese"
        assert env.evaluate()["success"] is False
        (joint,) = index.joints_of("yellow_cabinet_1_middle_region", "open")
        env.data.qpos[joint.qpos] = -0.16  # the middle drawer pulled out, as LIBERO opens it
        mujoco.mj_forward(env.model, env.data)
        assert env.evaluate()["success"] is True
        (knob,) = index.joints_of("yellow_stove_1", "turn")
        assert knob.articulation.on_threshold == 0.5  # the flat stove's rule
    finally:
        env.close()


@pytest.mark.slow
def test_certify_measures_a_libero_occ_file_from_its_own_init_states(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import json

    from occbench.cli import main

    path = occ_file(*GOAL)
    assert main(["certify", str(path), "--states", "1", "--json"]) == 0
    cams = json.loads(capsys.readouterr().out)["objects"][str(path)]["cameras"]
    assert set(cams["agentview"]) == {"akita_black_bowl_1", "plate_1"}
    assert cams["agentview"]["plate_1"]["mean"] < 0.1  # LIBERO-Occ hides the plate from it
    assert cams["wrist"]["plate_1"]["mean"] > 0.5  # and not from the wrist
    assert cams["agentview"]["akita_black_bowl_1"]["mean"] > 0.5
