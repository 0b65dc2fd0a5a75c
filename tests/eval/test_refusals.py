"""Every refusal rule of the leaderboard has a negative test (issue 18).

tests/eval/test_honest.py and tests/eval/test_leaderboard.py already refuse a task
file, model or init-state file other than the suite's, a hand-edited summary or
average, an incomplete run, a board's episode count and a name clash; this file
fills the rest: the task set, the warm-up, the control rate, the max steps, the
summary's manifest, its other recomputed keys, the official episode count. (The certificate's
thresholds and a scene whose cue is in plain view: tests/suite/test_certify.py.)
"""

import json
import re
import shutil

import pytest

from occbench import catalog
from occbench.cli import main
from occbench.eval import leaderboard
from occbench.eval.episode import EpisodeRecord
from occbench.eval.integrity import goal_atoms
from occbench.eval.runner import RUN_FILE, RunSettings, append_record, resolve_max_steps
from occbench.eval.score import manifest
from occbench.eval.summary import write_outputs

TASKS = tuple(catalog.task_files("occlusion-lite"))
SUITE_STEPS = resolve_max_steps(TASKS)


def fake_run(path, *, tasks=TASKS, episodes=50, max_steps=None, tamper=None, wins=20, seed=0,
             policy="fake", needs=None, policy_args=None, isolation="process"):  # fmt: skip
    """A run folder as `occbench score` writes it, with made-up outcomes (5 errors per task)."""
    path.mkdir(parents=True)
    steps = dict(max_steps or {t: SUITE_STEPS[t] for t in tasks})
    settings = RunSettings(policy=policy, tasks=tasks, episodes=episodes, max_steps=steps,
                           seed=seed, policy_args=dict(policy_args or {}),
                           isolation=isolation)  # fmt: skip
    info = manifest(settings, needs)
    if tamper:
        tamper(info)
    (path / RUN_FILE).write_text(json.dumps({"settings": settings.protocol(), "manifest": info}))
    records = []
    for task in tasks:
        atoms = goal_atoms(task)
        for i in range(episodes):
            error = "RuntimeError: boom" if i >= episodes - 5 else None
            won = i < wins and error is None
            n = 10 if won or error else steps[task]  # a failure without an error runs to max
            r = EpisodeRecord(task, i, i, seed + i, won, n, 0.1, dict.fromkeys(atoms, won), error)
            append_record(path, r)
            records.append(r)
    write_outputs(path, records, policy, tasks, info)
    return path


def refused(run, match):
    with pytest.raises(leaderboard.SubmissionError, match=match):
        leaderboard.validate(run)


def test_the_reference_run_is_accepted(tmp_path):
    """The run every negative test below changes in one respect is itself accepted."""
    fresh = leaderboard.validate(fake_run(tmp_path / "run"))
    assert fresh["tasks"][TASKS[0]]["successes"] == 20 and fresh["tasks"][TASKS[0]]["errors"] == 5


def test_a_vision_run_whose_policy_ran_in_the_envs_process_is_refused(tmp_path):
    run = fake_run(tmp_path / "run", isolation="none")
    with pytest.raises(leaderboard.SubmissionError, match="ran in the env's process .isolation "
                       "none.*--isolation auto"):  # fmt: skip
        leaderboard.add(run, root=tmp_path / "lb")
    assert not (tmp_path / "lb").exists()


def test_a_run_whose_manifest_claims_isolation_its_settings_do_not_is_refused(tmp_path):
    def claim(info):
        info["policy"]["isolation"] = "process"

    run = fake_run(tmp_path / "run", isolation="none", tamper=claim)
    with pytest.raises(leaderboard.SubmissionError, match="settings say isolation none, its "
                       "manifest says process"):  # fmt: skip
        leaderboard.validate(run)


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


# -- a run's own files agree among themselves (issue 28) -------------------------------


def forge(run, change=None, run_json=None):
    """Edit a run's records (``change``: records -> records) or its ``run.json``, then
    recompute its summary from them, as a forger who knows the format would."""
    from occbench.eval.runner import EPISODES_FILE, read_records

    records = read_records(run)
    if change is not None:
        records = change(records)
        (run / EPISODES_FILE).write_text("".join(json.dumps(r.as_json()) + "\n" for r in records))
    doc = json.loads((run / RUN_FILE).read_text())
    if run_json is not None:
        run_json(doc)
        (run / RUN_FILE).write_text(json.dumps(doc))
    tasks = doc["settings"]["tasks"]
    write_outputs(run, records, doc["settings"]["policy"], tasks, doc["manifest"])
    return run


def test_a_forged_run_is_recomputed_to_match_its_summary(tmp_path):
    """The forgeries below pass the recomputation: only the new checks stop them."""
    from occbench.eval.runner import read_records
    from occbench.eval.summary import summarize

    run = forge(fake_run(tmp_path / "run"), lambda rs: rs + rs[:3])
    summary = json.loads((run / "summary.json").read_text())
    fresh = summarize(read_records(run), "fake", list(TASKS), summary["manifest"])
    assert summary["tasks"][TASKS[0]]["episodes"] == 53
    assert fresh["tasks"] == summary["tasks"] and fresh["average"] == summary["average"]


def test_duplicate_records_are_refused(tmp_path, capsys):
    """Issue 28: 10 records for 2 episodes per task, the summary recomputed to match."""

    def duplicate(records):  # each episode a success, recorded five times
        for r in records:
            r.success, r.error, r.subgoals = True, None, dict.fromkeys(r.subgoals, True)
        return [r for r in records for _ in range(5)]

    run = fake_run(tmp_path / "run", episodes=2, wins=2)
    forge(run, duplicate)
    assert json.loads((run / "summary.json").read_text())["tasks"][TASKS[0]]["episodes"] == 10
    root = tmp_path / "board"
    assert main(["leaderboard", "add", str(run), "--root", str(root), "--episodes", "2"]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert err == [f"{run}: episodes.jsonl: {TASKS[0]} episode 0 is recorded twice; a run "
                   "records each episode once"]  # fmt: skip
    assert not (root / "submissions").exists()


def test_max_steps_edited_to_the_suites_are_refused(tmp_path):
    """A run made with 300 more steps on one task, its run.json edited to the suite's."""
    task = TASKS[1]
    longer = {**SUITE_STEPS, task: SUITE_STEPS[task] + 300}

    def to_suite(doc):
        doc["settings"]["max_steps"] = dict(SUITE_STEPS)
        doc["manifest"]["protocol"]["max_steps"] = dict(SUITE_STEPS)

    run = forge(fake_run(tmp_path / "run", max_steps=longer), run_json=to_suite)
    refused(run, f"{task} episode 20 took {longer[task]} steps, more than the run's max_steps "
                 f"{SUITE_STEPS[task]}$")  # fmt: skip


def test_max_steps_edited_in_the_settings_only_are_refused(tmp_path):
    task = TASKS[1]
    longer = {**SUITE_STEPS, task: SUITE_STEPS[task] + 300}

    def edit(doc):
        doc["settings"]["max_steps"] = dict(SUITE_STEPS)

    run = forge(fake_run(tmp_path / "run", max_steps=longer), run_json=edit)
    refused(run, "run.json's settings say max_steps .* its manifest says .* one of them was edited")


def test_a_run_with_fewer_steps_edited_to_the_suites_is_refused(tmp_path):
    """Its failures stopped before the suite's max steps: they show the real limit."""
    task = TASKS[2]
    shorter = {**SUITE_STEPS, task: SUITE_STEPS[task] - 100}

    def to_suite(doc):
        doc["settings"]["max_steps"] = dict(SUITE_STEPS)
        doc["manifest"]["protocol"]["max_steps"] = dict(SUITE_STEPS)

    run = forge(fake_run(tmp_path / "run", max_steps=shorter), run_json=to_suite)
    refused(run, f"{task} episode 20 failed without an error after {shorter[task]} steps; "
                 f"a failure runs to the run's max_steps {SUITE_STEPS[task]}$")  # fmt: skip


def _flip(records, at=(TASKS[3], 30), **changes):
    for r in records:
        if (r.task, r.episode) == at:
            for key, value in changes.items():
                setattr(r, key, value)
    return records


def test_a_success_whose_goal_atoms_are_false_is_refused(tmp_path):
    """A failure at max steps turned into a success, its atoms left as they were."""
    run = forge(fake_run(tmp_path / "run"), lambda rs: _flip(rs, success=True))
    atoms = sorted(goal_atoms(TASKS[3]))
    refused(run, f"{TASKS[3]} episode 30 says success true while its goal atoms say "
                 f"{re.escape(str(atoms))} are false$")  # fmt: skip


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"success": True, "subgoals": {}}, "records the goal atoms \\[\\], the task's are"),
        ({"success": True, "subgoals": {"(On moon table)": True}}, "records the goal atoms"),
        ({"episode": 31, "init_index": 31, "seed": 31}, "episode 31 is recorded twice"),
        ({"episode": 50}, "episode 50: the run has episodes 0 to 49$"),
        ({"seed": 7}, "episode 30 started from init state 30 with seed 7; the protocol's are 30"),
        ({"init_index": 3}, "started from init state 3 with seed 30"),
        ({"task": "scene9_moon"}, "scene9_moon episode 30: a record of a task the run does not"),
    ],
)
def test_records_the_protocol_could_not_have_made_are_refused(tmp_path, changes, message):
    run = forge(fake_run(tmp_path / "run"), lambda rs: _flip(rs, **changes))
    refused(run, message)


def test_a_success_that_ended_in_an_error_is_refused(tmp_path):
    run = forge(fake_run(tmp_path / "run"), lambda rs: _flip(rs, at=(TASKS[3], 47), success=True))
    refused(run, f"{TASKS[3]} episode 47 is a success that ended in an error$")


def test_a_record_line_that_is_not_a_record_is_refused(tmp_path):
    run = fake_run(tmp_path / "run")
    lines = (run / "episodes.jsonl").read_text().splitlines()
    lines[25] = lines[25].replace('"success": false', '"success": "yes"')
    (run / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    refused(run, "episodes.jsonl line 26: success is 'yes', not a bool$")


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('"steps": 10', '"steps": -5', "steps is -5, not a count \\(0 or more\\)$"),
        ('"clipped_actions": 0', '"clipped_actions": -1',
         "clipped_actions is -1, not a count \\(0 or more\\)$"),
        ('"wall_s": 0.1', '"wall_s": NaN', "wall_s is nan, not a duration \\(0 or more\\)$"),
        ('"wall_s": 0.1', '"wall_s": -1.0', "wall_s is -1.0, not a duration \\(0 or more\\)$"),
    ],
)  # fmt: skip
def test_a_success_with_negative_counts_or_time_is_refused(tmp_path, old, new, message):
    """A success's steps are not compared with max steps from below: -5 passed before."""
    run = fake_run(tmp_path / "run")
    lines = (run / "episodes.jsonl").read_text().splitlines()
    assert '"success": true' in lines[2] and old in lines[2]
    lines[2] = lines[2].replace(old, new)
    (run / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    refused(run, "episodes.jsonl line 3: " + message)


def test_another_seed_is_refused_on_the_official_boards_only(tmp_path):
    run = fake_run(tmp_path / "run", seed=7)
    refused(run, "scored with --seed 7; this board's protocol seed is 0$")
    assert leaderboard.board_seed(leaderboard.leaderboard_root()) == 0
    assert leaderboard.board_seed(leaderboard.look_root("occlusion")) == 0
    assert leaderboard.board_seed(tmp_path / "board") is None
    row = leaderboard.add(run, root=tmp_path / "board")  # an experiment's board: any seed
    assert json.loads(row.read_text())["manifest"]["protocol"]["seed"] == 7


def test_the_expert_edited_to_unprivileged_is_refused(tmp_path):
    from occbench.policies.scripted import ScriptedPolicy

    def unprivileged(info):
        info["policy"]["privileged"] = False
        info["policy"]["inputs"]["privileged"] = False

    run = fake_run(tmp_path / "run", policy="scripted", needs=ScriptedPolicy.needs,
                   tamper=unprivileged)  # fmt: skip
    refused(
        run,
        "policy 'scripted' is registered as reading the simulator's state "
        "\\(needs privileged\\), but the run's manifest says privileged false$",
    )
    honest = fake_run(tmp_path / "honest", policy="scripted", needs=ScriptedPolicy.needs)
    assert leaderboard.validate(honest)["manifest"]["policy"]["privileged"] is True


def test_a_policy_privileged_by_its_options_edited_to_unprivileged_is_refused(tmp_path):
    """replay's class reads nothing; with shift=K it runs the expert in an env of its own."""
    from occbench.policies.base import Needs

    def unprivileged(info):
        info["policy"]["privileged"] = False
        info["policy"]["inputs"]["privileged"] = False

    needs = Needs(cameras=(), state=False, privileged=True)
    run = fake_run(tmp_path / "run", policy="replay", policy_args={"shift": "1"}, needs=needs,
                   tamper=unprivileged)  # fmt: skip
    refused(
        run,
        "policy 'replay' with options {'shift': '1'} is registered as reading the simulator's "
        "state \\(needs privileged\\), but the run's manifest says privileged false$",
    )
    honest = fake_run(tmp_path / "honest", policy="replay", policy_args={"shift": "1"},
                      needs=needs)  # fmt: skip
    assert leaderboard.validate(honest)["manifest"]["policy"]["privileged"] is True


def test_a_privileged_policy_named_by_import_path_edited_to_unprivileged_is_refused(tmp_path):
    """Not registered, but installed where the board is built: its class says privileged."""
    from fake_policies import Explodes

    def unprivileged(info):
        info["policy"]["privileged"] = False
        info["policy"]["inputs"]["privileged"] = False

    run = fake_run(tmp_path / "run", policy="fake_policies:Explodes", needs=Explodes.needs,
                   tamper=unprivileged)  # fmt: skip
    refused(run, "policy 'fake_policies:Explodes' is registered as reading the simulator's state")
    ghost = fake_run(tmp_path / "ghost", policy="not_installed_here:Policy", tamper=unprivileged)
    assert leaderboard.validate(ghost)["manifest"]["policy"]["privileged"] is False


def test_a_privileged_flag_edited_alone_is_refused(tmp_path):
    from occbench.policies.base import Needs

    run = fake_run(tmp_path / "run", needs=Needs(sim_state=True),
                   tamper=lambda info: info["policy"].update(privileged=False))  # fmt: skip
    refused(run, "the manifest's policy inputs read the simulator's state, but it says "
                 "privileged false$")  # fmt: skip


# -- broken files: one line, exit 2, nothing written (issue 28.3) ----------------------


def one_line(capsys):
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("entry", [[], "50", None, 3])
def test_a_summary_whose_task_entry_is_not_an_object_is_one_line(tmp_path, capsys, entry):
    run = fake_run(tmp_path / "run")
    _edit(run / "summary.json", lambda s: s["tasks"].update({TASKS[1]: entry}))
    root = tmp_path / "board"
    assert main(["leaderboard", "add", str(run), "--root", str(root)]) == 2
    assert one_line(capsys) == (
        f"{run}: summary.json's entry for {TASKS[1]} is {entry!r}, not an object"
    )
    assert not root.exists()


def test_a_summary_whose_tasks_are_a_list_is_one_line(tmp_path, capsys):
    run = fake_run(tmp_path / "run")
    _edit(run / "summary.json", lambda s: s.update(tasks=list(TASKS)))
    assert main(["leaderboard", "add", str(run), "--root", str(tmp_path / "board")]) == 2
    assert one_line(capsys) == f"{run}: summary.json's tasks is not an object of tasks"


@pytest.fixture()
def board(tmp_path):
    """A board with one row, not built yet."""
    root = tmp_path / "board"
    leaderboard.add(fake_run(tmp_path / "run"), name="A", root=root)
    return root


def test_a_row_edited_after_it_was_added_is_refused_on_build(board, capsys):
    """The page shows only numbers its stored episodes give: a row's rate edited by hand
    (its successes, interval and average to match) is one line, and nothing is built."""
    path = board / "submissions" / "a.json"
    row = json.loads(path.read_text())
    cell = row["tasks"][TASKS[0]]
    cell.update(successes=50, success_rate=1.0, ci95=[0.93, 1.0])
    row["average"] = sum(t["success_rate"] for t in row["tasks"].values()) / len(TASKS)
    path.write_text(json.dumps(row))
    assert main(["leaderboard", "build", "--root", str(board)]) == 2
    assert one_line(capsys) == (
        f"{path}: {TASKS[0]} successes is 50, but its episodes (a.episodes.jsonl) give 20: "
        "the row was edited after it was added"
    )
    assert not (board / "README.md").exists() and not (board / "index.html").exists()


def test_an_official_board_shows_no_row_without_its_episodes(board, capsys, monkeypatch):
    (board / "submissions" / "a.episodes.jsonl").unlink()
    leaderboard.build(board)  # an experiment board's older rows kept no copy (history)
    monkeypatch.setattr(leaderboard, "leaderboard_root", lambda: board)
    assert main(["leaderboard", "build", "--root", str(board)]) == 2
    assert one_line(capsys) == (
        f"{board / 'submissions' / 'a.json'}: the row keeps no episodes (a.episodes.jsonl); "
        "an official board shows only rows recomputed from their episodes"
    )


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda text: text[: len(text) // 2], "a.json: not a readable row (Unterminated string"),
        (lambda text: json.dumps({k: v for k, v in json.loads(text).items() if k != "average"}),
         "a.json: average is None, not a rate in [0, 1]"),
        (lambda text: text.replace('"success_rate": 0.4', '"success_rate": "high"', 1),
         f"a.json: {TASKS[0]} has no success rate and 95% interval"),
        (lambda text: text.replace('"name": "A"', '"name": "A\\n| B | 100 |"'),
         "a.json: name 'A\\n| B | 100 |' holds the control character"),
    ],  # fmt: skip
)
def test_a_broken_row_on_build_is_one_line_and_nothing_built(board, capsys, damage, message):
    row = board / "submissions" / "a.json"
    row.write_text(damage(row.read_text()))
    assert main(["leaderboard", "build", "--root", str(board)]) == 2
    line = one_line(capsys)
    assert line.startswith(f"{row}: ") and message in line, line
    assert not (board / "README.md").exists() and not (board / "index.html").exists()


@pytest.mark.parametrize("episodes", ['"many"', "-1", "0", "true", "2.5", "null"])
def test_a_board_json_with_bad_episodes_is_one_line_on_build(board, capsys, episodes):
    (board / "board.json").write_text('{"episodes": ' + episodes + "}")
    assert main(["leaderboard", "build", "--root", str(board)]) == 2
    assert one_line(capsys) == (
        f"{board / 'board.json'}: episodes is {json.loads(episodes)!r}; episodes per task "
        "are a whole number from 1 to 10000"
    )
    assert not (board / "README.md").exists()


def test_a_truncated_board_json_is_one_line_on_build(board, capsys):
    (board / "board.json").write_text('{"episodes": 5')
    assert main(["leaderboard", "build", "--root", str(board)]) == 2
    assert one_line(capsys).startswith(f"{board / 'board.json'} is not readable JSON")


@pytest.mark.parametrize("episodes", ["-1", "0", "10001"])
def test_add_with_bad_episodes_writes_nothing(tmp_path, capsys, episodes):
    run = fake_run(tmp_path / "run")
    root = tmp_path / "board"
    assert main(["leaderboard", "add", str(run), "--root", str(root), "--episodes", episodes]) == 2
    assert one_line(capsys) == (
        f"--episodes is {episodes}; episodes per task are a whole number from 1 to 10000"
    )
    assert not root.exists()


def test_a_refused_first_run_leaves_no_board_json(tmp_path, capsys):
    """A new board's episode count is recorded with its first row, not before."""
    run = fake_run(tmp_path / "run", episodes=5, wins=2)
    _edit(run / "summary.json", lambda s: s.update(average=0.9))
    root = tmp_path / "board"
    assert main(["leaderboard", "add", str(run), "--root", str(root), "--episodes", "5"]) == 2
    assert "average 0.9 is not the episodes'" in one_line(capsys)
    assert not root.exists()


def test_build_of_a_missing_or_non_board_folder_creates_nothing(tmp_path, capsys):
    missing = tmp_path / "nowhere"
    assert main(["leaderboard", "build", "--root", str(missing)]) == 2
    assert one_line(capsys) == f"{missing}: no such board (a folder that `leaderboard add` made)"
    assert not missing.exists()
    plain = tmp_path / "plain"
    plain.mkdir()
    assert main(["leaderboard", "build", "--root", str(plain)]) == 2
    assert one_line(capsys) == f"{plain}: not a board (it has no board.json and no submissions/)"
    assert list(plain.iterdir()) == []
