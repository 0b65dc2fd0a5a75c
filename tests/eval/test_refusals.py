"""Every refusal rule of the leaderboard has a negative test (issue 18).

tests/eval/test_honest.py and tests/eval/test_leaderboard.py already refuse a task
file, model or init-state file other than the suite's, a hand-edited summary or
average, an incomplete run, a board's episode count and a name clash; this file
fills the rest: the task set, the warm-up, the control rate, the max steps, the
summary's manifest, its other recomputed keys, the official episode count. (The certificate's
thresholds and a scene whose cue is in plain view: tests/suite/test_certify.py.)
"""

import json
import shutil

import pytest

from occbench import catalog
from occbench.cli import main
from occbench.eval import leaderboard
from occbench.eval.episode import EpisodeRecord
from occbench.eval.runner import RUN_FILE, RunSettings, append_record, resolve_max_steps
from occbench.eval.score import manifest
from occbench.eval.summary import write_outputs

TASKS = tuple(catalog.task_files("occlusion-lite"))
SUITE_STEPS = resolve_max_steps(TASKS)


def fake_run(path, *, tasks=TASKS, episodes=50, max_steps=None, tamper=None, wins=20):
    """A run folder as `occbench score` writes it, with made-up outcomes (5 errors per task)."""
    path.mkdir(parents=True)
    steps = dict(max_steps or {t: SUITE_STEPS[t] for t in tasks})
    settings = RunSettings(policy="fake", tasks=tasks, episodes=episodes, max_steps=steps)
    info = manifest(settings)
    if tamper:
        tamper(info)
    (path / RUN_FILE).write_text(json.dumps({"settings": settings.protocol(), "manifest": info}))
    records = []
    for task in tasks:
        for i in range(episodes):
            error = "RuntimeError: boom" if i >= episodes - 5 else None
            r = EpisodeRecord(task, i, i, i, i < wins, 10, 0.1, {}, error)
            append_record(path, r)
            records.append(r)
    write_outputs(path, records, "fake", tasks, info)
    return path


def refused(run, match):
    with pytest.raises(leaderboard.SubmissionError, match=match):
        leaderboard.validate(run)


def test_the_reference_run_is_accepted(tmp_path):
    """The run every negative test below changes in one respect is itself accepted."""
    fresh = leaderboard.validate(fake_run(tmp_path / "run"))
    assert fresh["tasks"][TASKS[0]]["successes"] == 20 and fresh["tasks"][TASKS[0]]["errors"] == 5


# -- the leaderboard -------------------------------------------------------------------


def test_a_run_missing_a_task_is_refused(tmp_path):
    run = fake_run(tmp_path / "run", tasks=TASKS[1:])
    refused(run, "the run covers .* the occlusion-lite suite is")


def test_a_run_with_an_extra_task_is_refused(tmp_path):
    folder = tmp_path / "x"
    folder.mkdir()
    shutil.copy(catalog.resolve("scene2_bowl"), folder / "other.bddl")
    tasks = (*TASKS, str(folder / "other.bddl"))
    steps = {**SUITE_STEPS, tasks[-1]: 100}
    refused(fake_run(tmp_path / "run", tasks=tasks, max_steps=steps), "the run covers")


def test_a_summary_over_other_tasks_than_the_run_is_refused(tmp_path):
    run = fake_run(tmp_path / "run")
    summary = json.loads((run / "summary.json").read_text())
    summary["tasks"].pop(TASKS[0])
    (run / "summary.json").write_text(json.dumps(summary))
    refused(run, "the run covers")


def test_fewer_episodes_than_the_official_50_are_refused(tmp_path):
    refused(
        fake_run(tmp_path / "run", episodes=10, wins=3), "10 episodes per task; the protocol is 50"
    )


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("warmup_steps", 0, "warm-up 0, protocol 10"),
        ("warmup_steps", 11, "warm-up 11, protocol 10"),
        ("control_hz", 10, "control rate 10 Hz, protocol 20 Hz"),
    ],
)
def test_another_warm_up_or_control_rate_is_refused(tmp_path, key, value, message):
    def tamper(info):
        info["protocol"][key] = value

    refused(fake_run(tmp_path / "run", tamper=tamper), message)


@pytest.mark.parametrize("delta", [-10, 10])
def test_other_max_steps_are_refused(tmp_path, delta):
    task = TASKS[3]
    steps = {**SUITE_STEPS, task: SUITE_STEPS[task] + delta}
    refused(
        fake_run(tmp_path / "run", max_steps=steps),
        f"{task} ran with max_steps {steps[task]}, the suite's is {SUITE_STEPS[task]}",
    )


def test_a_summary_with_another_manifest_than_the_run_is_refused(tmp_path):
    run = fake_run(tmp_path / "run")
    summary = json.loads((run / "summary.json").read_text())
    summary["manifest"]["protocol"]["warmup_steps"] = 0  # the run itself said 10
    (run / "summary.json").write_text(json.dumps(summary))
    refused(run, "summary.json's manifest is not the run's")


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("errors", 0),
        ("episodes", 49),
        ("success_rate", 0.5),
        ("ci95", [0.0, 1.0]),
        ("ci95", 0.5),
        ("ci95", None),
        ("successes", "20"),
    ],  # fmt: skip
)
def test_every_recomputed_key_is_checked(tmp_path, key, value):
    run = fake_run(tmp_path / "run")
    summary = json.loads((run / "summary.json").read_text())
    summary["tasks"][TASKS[4]][key] = value
    (run / "summary.json").write_text(json.dumps(summary))
    refused(run, f"says {TASKS[4]} {key} = .* but its episodes.jsonl gives")


def test_a_refused_run_through_the_cli_is_one_line_and_nothing_stored(tmp_path, capsys):
    def tamper(info):
        info["protocol"]["warmup_steps"] = 3

    run = fake_run(tmp_path / "run", tamper=tamper)
    root = tmp_path / "board"
    assert main(["leaderboard", "add", str(run), "--root", str(root)]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and "warm-up 3, protocol 10" in err[0]
    assert not (root / "submissions").exists()


def test_numbers_are_compared_to_1e_9_and_lists_item_by_item():
    same = leaderboard._same
    assert same(0.1 + 0.2, 0.3) and same(20, 20.0) and same([0.1, 0.2], (0.1, 0.2 + 1e-12))
    assert not same(1.0, 1.0 + 2e-9) and not same([1, 2], [1, 2, 3]) and not same([1], [2])
    assert not same([0.1, 0.2], None) and not same(None, [0.1]) and not same("20", 20)
    assert same(0.0, 1e-9) and not same(0.0, 2e-9)  # the tolerance itself is accepted
    assert same("a", "a") and same(None, None) and not same("a", "b")


def _edit(path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    ("file", "change", "message"),
    [
        ("summary.json", lambda s: s.pop("tasks"), "the run covers"),
        ("summary.json", lambda s: s["tasks"].pop(TASKS[2]), "the run covers"),
        ("run.json", lambda r: r["manifest"].pop("task_sha256"), "scored on file sha256 None"),
        ("run.json", lambda r: r["manifest"].pop("model_hash"), "scored on model None"),
        ("run.json", lambda r: r["manifest"].pop("init_state_sha256"), "from init states None"),
        ("run.json", lambda r: r["settings"].pop("max_steps"), "ran with max_steps None"),
        ("run.json", lambda r: r.update(manifest={}), "has no settings or no manifest"),
        ("run.json", lambda r: r.update(settings=[]), "has no settings or no manifest"),
    ],
)
def test_a_malformed_run_is_refused_naming_the_folder(tmp_path, file, change, message):
    """Keys missing from a run's files are refused in words, never with a traceback."""
    run = fake_run(tmp_path / "run")
    _edit(run / file, change)
    if file == "run.json":  # keep the summary's copy of the manifest in step
        manifest = json.loads((run / file).read_text()).get("manifest")
        _edit(run / "summary.json", lambda s: s.update(manifest=manifest))
    with pytest.raises(leaderboard.SubmissionError, match=message) as err:
        leaderboard.validate(run)
    assert str(err.value).startswith(f"{run}: ")


def test_unreadable_files_are_refused_naming_the_folder(tmp_path):
    run = fake_run(tmp_path / "run")
    (run / "summary.json").write_text("{not json")
    with pytest.raises(leaderboard.SubmissionError, match="summary.json is not readable") as err:
        leaderboard.validate(run)
    assert str(err.value).startswith(f"{run}: ")
    (run / "summary.json").unlink()
    with pytest.raises(leaderboard.SubmissionError, match="not a finished occbench run") as err:
        leaderboard.validate(run)
    assert str(err.value).startswith(f"{run}: ")
