"""The occlusion suite: its tasks, their sheets, init states, and the occlusion certificate."""

import json
import shutil

import numpy as np
import pytest

from occbench import catalog, init_states
from occbench.cli import main
from occbench.env import OccEnv
from occbench.init_states import InitStateError
from occbench.scene.visibility import resolve_target, visible_fraction
from occbench.suite import calibrate
from occbench.suite.certify import certify_task

PAPER = {
    "scene1_bowl": "open the bottom drawer of the cabinet and put the bowl in it",
    "scene2_bowl": "put the black bowl on the left plate",
    "scene4_wine": "pick up the wine bottle at the back and put it on the wine rack",
    "scene4_drawer": (
        "put the black bowl at the left in the bottom drawer of the cabinet and close it"
    ),
    "scene7_mug": "put the yellow and white mug on the plate",
    "scene8_moka": "turn off the stove and put the moka pot on top of the cabinet",
}
TASKS = sorted(PAPER)
LIBERO_LOOK = [f"occlusion/{t}" for t in TASKS]  # the same files in LIBERO's world


def test_suite_is_the_papers_six_tasks():
    files = catalog.task_files("occlusion-lite")
    assert sorted(files) == TASKS
    for task_id, path in files.items():
        assert catalog.load(path).language == PAPER[task_id]


@pytest.mark.parametrize("task", TASKS)
def test_sheet_says_what_is_randomised_success_and_cue(task):
    sheet = catalog.load(task).sheet
    assert sheet.startswith(f"{task}: {PAPER[task]}.")
    for heading in ("Task:", "Randomised:", "Success:", "Critical cue:"):
        assert heading in sheet
    instance = catalog.load(task).critical_cue.instance
    assert instance in {d.name for d in catalog.load(task).declarations}


def test_tasks_json_lists_the_documented_keys(capsys):
    assert main(["tasks", "--suite", "occlusion-lite", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in rows] == TASKS
    keys = {"id", "instruction", "bddl", "sha256", "max_steps", "init_states", "sheet"}
    assert all(keys <= set(r) for r in rows)
    assert all(r["init_states"] == 50 for r in rows)
    assert all(isinstance(r["max_steps"], int) and r["max_steps"] > 0 for r in rows)


@pytest.mark.parametrize("task", TASKS + LIBERO_LOOK)
def test_stored_init_states_belong_to_todays_model(task):
    env = OccEnv(task, cameras=())
    stored = init_states.load(catalog.init_state_file(task), env.model_hash)
    assert stored.states.shape == (50, env.get_state().shape[0])
    np.testing.assert_array_equal(stored.seeds, np.arange(50))
    env.close()


def test_init_states_regenerate_bit_for_bit():
    path = catalog.resolve("scene2_bowl")
    stored = init_states.load(init_states.path_for(path))
    fresh = calibrate.generate(path, count=3, progress=False)
    np.testing.assert_array_equal(fresh.states, stored.states[:3])
    assert fresh.model_hash == stored.model_hash


def test_init_state_index_restores_the_stored_state():
    env = OccEnv("scene2_bowl", cameras=(), sim_state=True)
    stored = init_states.load(init_states.path_for(catalog.resolve("scene2_bowl")))
    obs, _ = env.reset(options={"init_state": 7})
    np.testing.assert_array_equal(obs["sim_state"], stored.states[7])
    obs, _ = env.reset(options={"init_state": 57})  # wraps
    np.testing.assert_array_equal(obs["sim_state"], stored.states[7])
    env.close()


def test_wrong_model_hash_is_refused(tmp_path):
    src = init_states.path_for(catalog.resolve("scene2_bowl"))
    stored = init_states.load(src)
    bad = init_states.InitStates(stored.task_id, stored.states, stored.seeds, "0" * 64)
    path = init_states.save(bad, tmp_path / "scene2_bowl.npz")
    with pytest.raises(InitStateError, match="regenerate with `occbench init-states --tasks"):
        init_states.load(path, stored.model_hash)
    # an env built from a task file whose init states do not match refuses to use them
    task_dir = tmp_path / "suite"
    (task_dir / "init_states").mkdir(parents=True)
    shutil.copy(catalog.resolve("scene2_bowl"), task_dir / "scene2_bowl.bddl")
    shutil.copy(path, task_dir / "init_states" / "scene2_bowl.npz")
    env = OccEnv(task_dir / "scene2_bowl.bddl", cameras=())
    with pytest.raises(InitStateError, match="made for model 000000000000"):
        env.reset(options={"init_state": 0})
    env.close()


def test_not_an_init_state_file(tmp_path):
    path = tmp_path / "x.npz"
    np.savez(path, something=np.zeros(3))
    with pytest.raises(InitStateError, match="not an occbench init-state file"):
        init_states.load(path)


@pytest.mark.parametrize("task", TASKS)
def test_cue_hidden_from_the_agent_view_and_seen_by_the_ring_at_the_init_states(task):
    cert = certify_task(task, states=3, episodes=False)
    assert cert.stat("agentview", cert.critical)["mean"] <= 0.35, cert.as_json()
    assert cert.best_ring[1] >= 0.70


NOT_YET: dict[str, str] = {  # task id -> why its cue is not hidden yet (see certificate.md)
    "occlusion/scene4_wine": "the rack drawn far back at the table's middle (x < -0.2, "
    "y < 0.34) shows its top over LIBERO's 15 cm box: agent view 0.36 over all 50 init "
    "states (bound 0.35), 0.41 over the first 3",
}


@pytest.mark.slow
@pytest.mark.parametrize(
    "task",
    [
        pytest.param(t, marks=pytest.mark.xfail(strict=True, reason=NOT_YET[t]))
        if t in NOT_YET
        else t
        for t in TASKS + LIBERO_LOOK
    ],
)
def test_certificate_along_an_expert_episode(task):
    """The whole rule, averaged as the certificate averages it, along the expert's episodes
    from the first 3 init states (more when the board records it losing them all): a cue's
    place varies, and the rule holds on average, not on every init state (the full table:
    leaderboard/certificate.md)."""
    from board_records import first_solved

    first = first_solved(task)
    cert = certify_task(task, states=max(first + 1, 3))
    assert cert.episodes[first].success
    assert cert.passed, cert.checks()


def test_visible_fraction_is_one_unoccluded_and_zero_out_of_view():
    from occbench.scene.render import CameraRenderer
    from occbench.scene.ring import ring

    env = OccEnv("tests/data/bddl/predicates_scene.bddl", cameras=(), extra_cameras=ring())
    env.reset(seed=0)
    r = CameraRenderer(env.model)
    stove = resolve_target(env.model, env.scene.index, "flat_stove_1")
    frac, mask = visible_fraction(r, env.data, "overhead", stove, 128)
    assert frac == pytest.approx(1.0, abs=0.01) and mask.sum() > 50
    plate = resolve_target(env.model, env.scene.index, "plate_1")
    inst = env.scene.index.instance("plate_1")
    env.data.qpos[inst.free_qpos : inst.free_qpos + 3] = [0.0, 5.0, 0.5]  # far off the table
    import mujoco

    mujoco.mj_forward(env.model, env.data)
    frac, mask = visible_fraction(r, env.data, "overhead", plate, 128)
    assert frac == 0.0 and mask.sum() == 0
    r.close()
    env.close()
