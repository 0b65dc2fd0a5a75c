"""Two looks of one suite (issue 14.1): the six files as ``occlusion`` (LIBERO's world) and
``occlusion-lite`` (the built-in objects); the provider follows the task id, not the file."""

import json

import pytest

from occbench import catalog, init_states
from occbench.cli import main
from occbench.env import OccEnv
from occbench.eval import leaderboard
from occbench.eval.episode import EpisodeRecord
from occbench.eval.integrity import goal_atoms
from occbench.eval.runner import RUN_FILE, RunSettings, append_record, resolve_max_steps
from occbench.eval.score import manifest
from occbench.eval.summary import write_outputs

STEMS = ["scene1_bowl", "scene2_bowl", "scene4_drawer", "scene4_wine", "scene7_mug", "scene8_moka"]


def test_one_folder_two_suites_with_their_ids_and_providers():
    assert {"occlusion", "occlusion-lite"} <= set(catalog.shipped_suites())
    lite, full = catalog.suite("occlusion-lite"), catalog.suite("occlusion")
    assert list(lite.task_files()) == STEMS  # bare ids: today's, every stored run's
    assert list(full.task_files()) == [f"occlusion/{s}" for s in STEMS]
    assert list(lite.task_files().values()) == list(full.task_files().values())  # one file each
    assert (lite.provider, full.provider) == ("builtin", "libero")
    # the look's own init-state folder
    root = catalog.task_root() / "occlusion"
    assert lite.init_state_file("scene2_bowl") == root / "init_states" / "scene2_bowl.npz"
    assert full.init_state_file("occlusion/scene2_bowl") == (
        root / "init_states" / "libero" / "scene2_bowl.npz"
    )


@pytest.mark.parametrize(
    ("task", "suite", "canonical", "provider"),
    [
        ("scene2_bowl", "occlusion-lite", "scene2_bowl", "builtin"),
        ("occlusion-lite/scene2_bowl", "occlusion-lite", "scene2_bowl", "builtin"),
        ("occlusion/scene2_bowl", "occlusion", "occlusion/scene2_bowl", "libero"),
        (
            str(catalog.task_root() / "occlusion" / "scene2_bowl.bddl"),
            "occlusion-lite",
            "scene2_bowl",
            "builtin",
        ),  # fmt: skip
    ],
)
def test_the_provider_follows_the_id(task, suite, canonical, provider):
    found = catalog.find_task(task)
    assert found is not None and found[0].name == suite and found[1] == canonical
    assert catalog.provider_of(task) == provider
    if "/" in task and not task.endswith(".bddl"):
        assert catalog.canonical_id(task) == canonical


def test_an_unknown_stem_of_a_look_is_refused():
    assert catalog.find_task("occlusion/scene9_nothing") is None
    with pytest.raises(catalog.TaskNotFoundError):
        catalog.resolve("occlusion/scene9_nothing")


def test_the_two_looks_of_one_file_are_two_models():
    lite = OccEnv("scene2_bowl", cameras=())
    full = OccEnv("occlusion/scene2_bowl", cameras=())
    try:
        assert lite.scene.world.provider == "builtin" and full.scene.world.provider == "libero"
        assert lite.scene.arena_spec.name == "occbench_kitchen_table"
        assert full.scene.arena_spec.name != lite.scene.arena_spec.name
        assert lite.model_hash != full.model_hash
        # the bare id keeps its stored model: its init states load
        stored = init_states.load(catalog.init_state_file("scene2_bowl"))
        assert stored.model_hash == lite.model_hash
        assert lite.load_init_states().shape == (50, lite.get_state().shape[0])
        # the lite look's states are not the LIBERO look's
        with pytest.raises(init_states.InitStateError, match="made for model"):
            init_states.load(catalog.init_state_file("scene2_bowl"), full.model_hash)
    finally:
        lite.close()
        full.close()


def test_tasks_json_of_each_look(capsys):
    assert main(["tasks", "--suite", "occlusion", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in rows] == [f"occlusion/{s}" for s in STEMS]
    assert {r["suite"] for r in rows} == {"occlusion"} and {r["provider"] for r in rows} == {
        "libero"
    }
    assert main(["tasks", "--suite", "occlusion-lite", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in rows] == STEMS and {r["provider"] for r in rows} == {"builtin"}
    assert all(r["init_states"] == 50 for r in rows)


def test_a_look_writes_only_its_section(scratch_suite):
    before = json.loads((scratch_suite / "suite.json").read_text())
    meta = catalog.suite_meta("occlusion")
    meta.setdefault("tasks", {})["scene2_bowl"] = {"max_steps": 123}
    catalog.write_suite_meta("occlusion", meta)
    after = json.loads((scratch_suite / "suite.json").read_text())
    assert after["looks"]["occlusion-lite"] == before["looks"]["occlusion-lite"]
    assert after["looks"]["occlusion"]["tasks"]["scene2_bowl"] == {"max_steps": 123}
    assert after["looks"]["occlusion"]["provider"] == "libero"
    assert catalog.max_steps("occlusion/scene2_bowl") == 123
    assert (
        catalog.max_steps("scene2_bowl")
        == before["looks"]["occlusion-lite"]["tasks"]["scene2_bowl"]["max_steps"]
    )


def _lite_run(path, tamper=None):
    tasks = tuple(catalog.task_files("occlusion-lite"))
    settings = RunSettings(
        policy="fake", tasks=tasks, episodes=50, max_steps=dict(resolve_max_steps(tasks)),
        isolation="process",
    )
    info = manifest(settings)
    if tamper:
        tamper(info)
    path.mkdir(parents=True)
    (path / RUN_FILE).write_text(json.dumps({"settings": settings.protocol(), "manifest": info}))
    steps = settings.max_steps  # as runs record them: a failure runs to max steps, every
    records = [  # record carries the task's goal atoms
        EpisodeRecord(t, i, i, i, i < 40, 10 if i < 40 else steps[t], 0.1,
                      dict.fromkeys(goal_atoms(t), i < 40), None)
        for t in tasks for i in range(50)
    ]  # fmt: skip
    for r in records:
        append_record(path, r)
    write_outputs(path, records, "fake", tasks, info)
    return path


def test_a_run_of_one_look_is_refused_by_the_other(tmp_path):
    run = _lite_run(tmp_path / "lite")
    assert leaderboard.validate(run)["tasks"]["scene2_bowl"]["successes"] == 40
    assert leaderboard.run_suite(run) == "occlusion-lite"
    assert leaderboard.look_root("occlusion-lite") == leaderboard.leaderboard_root()
    assert leaderboard.look_root("occlusion") == leaderboard.leaderboard_root() / "looks" / (
        "occlusion"
    )
    # the LIBERO look's board: another task set
    with pytest.raises(leaderboard.SubmissionError, match="the occlusion suite is"):
        leaderboard.validate(run, suite="occlusion")
    # a LIBERO-look model under a bare id: refused by its model hash
    env = OccEnv("occlusion/scene2_bowl", cameras=())
    libero_hash = env.model_hash
    env.close()
    forged = _lite_run(
        tmp_path / "forged", tamper=lambda m: m["model_hash"].update(scene2_bowl=libero_hash)
    )
    with pytest.raises(leaderboard.SubmissionError, match=f"scored on model {libero_hash[:12]}"):
        leaderboard.validate(forged)


def test_the_manifest_records_the_look_and_its_provider():
    settings = RunSettings(policy="fake", tasks=("scene2_bowl",), episodes=1, max_steps={})
    suites = manifest(settings)["suites"]
    assert suites == {
        "occlusion-lite": {
            "kind": "folder",
            "folder": "occlusion",
            "look": "occlusion-lite",
            "provider": "builtin",
            "init_states": "init_states",
            "instruction": ":language",
        }
    }


def test_a_run_of_the_libero_look_goes_to_its_board(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    tasks = [f"occlusion/{s}" for s in STEMS]
    (run / RUN_FILE).write_text(json.dumps({"settings": {"tasks": tasks}, "manifest": {}}))
    assert leaderboard.run_suite(run) == "occlusion"
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    doc = {"settings": {"tasks": ["scene2_bowl", "occlusion/scene2_bowl"]}, "manifest": {}}
    (mixed / RUN_FILE).write_text(json.dumps(doc))
    assert leaderboard.run_suite(mixed) == "occlusion-lite"  # then refused as another task set
