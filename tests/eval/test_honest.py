"""Honest scores: what a careless or hostile user does is refused in one line, before any work.

Each test names the defect it guards against (issue 12).
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import fake_runs
import numpy as np
import pytest
from processes import alive, children

from occbench import catalog
from occbench.cli import main
from occbench.eval import leaderboard
from occbench.eval.episode import EpisodeRecord
from occbench.eval.runner import (
    RUN_FILE,
    RunSettings,
    read_records,
)
from occbench.eval.score import manifest, score

TASKS = tuple(catalog.task_files("occlusion-lite"))
TASK = "scene2_bowl"
REPO = Path(__file__).resolve().parents[2]
OPEN_ACTION = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


def fake_run(path, *, wins=25, episodes=50, tamper=None, privileged=False):
    """A run folder as `occbench score` writes it, with made-up outcomes."""
    from occbench.policies.base import Needs

    needs = Needs(cameras=("agentview",), privileged=privileged)
    return fake_runs.fake_run(path, TASKS, wins=wins, episodes=episodes, needs=needs,
                              tamper=tamper)  # fmt: skip


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# -- 1. the leaderboard trusts nothing it can recompute --------------------------------


def test_a_hand_edited_summary_is_refused(tmp_path):
    run = fake_run(tmp_path / "run", wins=0)
    summary = json.loads((run / "summary.json").read_text())
    for t in summary["tasks"].values():
        t.update(successes=50, success_rate=1.0, ci95=[0.93, 1.0])
    summary["average"] = 1.0
    (run / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(leaderboard.SubmissionError, match="successes = 50, but its episodes"):
        leaderboard.validate(run)


def test_only_the_average_edited_is_refused_too(tmp_path):
    run = fake_run(tmp_path / "run", wins=10)
    summary = json.loads((run / "summary.json").read_text())
    summary["average"] = 0.9
    (run / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(leaderboard.SubmissionError, match="average 0.9 is not the episodes' 0.2"):
        leaderboard.validate(run)


def test_the_stored_row_is_the_recomputed_one_with_its_episodes(tmp_path):
    root = tmp_path / "board"
    row = leaderboard.add(fake_run(tmp_path / "run", wins=20), name="A", root=root)
    stored = json.loads(row.read_text())
    assert stored["tasks"][TASKS[0]]["successes"] == 20
    assert stored["average"] == pytest.approx(0.4)
    copied = row.with_suffix(".episodes.jsonl").read_text().splitlines()
    assert len(copied) == 50 * len(TASKS)


def test_a_row_name_is_never_replaced_silently(tmp_path, capsys):
    root = tmp_path / "board"
    leaderboard.add(fake_run(tmp_path / "a", wins=5), name="Mine", root=root)
    with pytest.raises(leaderboard.SubmissionError, match="already has a row named 'Mine'"):
        leaderboard.add(fake_run(tmp_path / "b", wins=40), name="Mine", root=root)
    b = str(tmp_path / "b")
    assert main(["leaderboard", "add", b, "--name", "Mine", "--root", str(root)]) == 2
    assert "--replace" in one_line(capsys.readouterr().err)
    args = ["leaderboard", "add", b, "--name", "Mine", "--root", str(root), "--replace"]
    assert main(args) == 0
    assert json.loads((root / "submissions/mine.json").read_text())["average"] == pytest.approx(0.8)


@pytest.mark.parametrize("damage", ["no_manifest", "corrupt_summary", "empty"])
def test_a_broken_submission_is_one_line_and_exit_2(tmp_path, capsys, damage):
    run = fake_run(tmp_path / "run")
    if damage == "no_manifest":
        (run / RUN_FILE).write_text(json.dumps({"settings": {}}))
    elif damage == "corrupt_summary":
        (run / "summary.json").write_text('{"tasks": ')
    else:
        shutil.rmtree(run)
        run.mkdir()
    assert main(["leaderboard", "add", str(run), "--root", str(tmp_path / "board")]) == 2
    line = one_line(capsys.readouterr().err)
    assert str(run) in line
    assert not (tmp_path / "board" / "submissions").exists()


# -- 2. the manifest pins every input that decides a score ------------------------------


def test_the_manifest_pins_init_states_model_protocol_and_inputs():
    settings = RunSettings(policy="fake", tasks=(TASK,), max_steps={TASK: 180})
    from occbench.policies.base import Needs

    info = manifest(settings, Needs(cameras=("agentview", "wrist"), image_size=96))
    import hashlib

    npz = catalog.init_state_file(TASK)
    assert info["init_state_sha256"][TASK] == hashlib.sha256(npz.read_bytes()).hexdigest()
    from occbench import init_states

    assert info["model_hash"][TASK] == init_states.load(npz).model_hash
    assert info["protocol"]["warmup_steps"] == 10 and info["protocol"]["control_hz"] == 20
    assert info["protocol"]["max_steps"] == {TASK: 180}
    assert list(info["policy"]["inputs"]["cameras"]) == ["agentview", "wrist"]
    assert info["policy"]["inputs"]["image_size"] == 96
    assert info["policy"]["privileged"] is False


@pytest.mark.parametrize(
    ("field", "message"),
    [
        ("init_state_sha256", "scored from init states bad0bad0bad0"),
        ("model_hash", "scored on model bad0bad0bad0"),
        ("task_sha256", "scored on file sha256 bad0bad0bad0"),
    ],
)
def test_a_run_on_other_inputs_is_refused(tmp_path, field, message):
    def tamper(info):
        info[field][TASKS[2]] = "bad0" * 16

    with pytest.raises(leaderboard.SubmissionError, match=message):
        leaderboard.validate(fake_run(tmp_path / "run", tamper=tamper))


def test_edited_init_states_change_the_manifest(tmp_path):
    """A copy of a task whose .npz starts the bowl elsewhere scores under another hash."""
    folder = tmp_path / "copy"
    (folder / "init_states").mkdir(parents=True)
    shutil.copy(catalog.resolve(TASK), folder / f"{TASK}.bddl")
    npz = catalog.init_state_file(TASK)
    shutil.copy(npz, folder / "init_states" / npz.name)
    task = str(folder / f"{TASK}.bddl")
    before = catalog.init_state_sha256(task)
    assert before == catalog.init_state_sha256(TASK)
    import numpy as np

    with np.load(npz) as z:
        data = dict(z)
    data["states"] = data["states"].copy()
    data["states"][:, 1] += 0.01
    np.savez(folder / "init_states" / npz.name, **data)
    assert catalog.init_state_sha256(task) != before


# -- 3. privileged inputs are declared and shown ------------------------------------------


def test_a_privileged_run_is_marked_and_kept_out_of_the_vision_table(tmp_path):
    root = tmp_path / "board"
    leaderboard.add(fake_run(tmp_path / "v", wins=10), name="Vision", root=root)
    leaderboard.add(fake_run(tmp_path / "p", wins=50, privileged=True), name="Oracle", root=root)
    md, page = leaderboard.build(root)
    text = md.read_text()
    vision, privileged = text.split("## Vision policies")[1].split("## Privileged policies")
    assert "| Vision |" in vision and "Oracle" not in vision
    assert "| Oracle |" in privileged and "not comparable" in privileged
    assert "<h2>Privileged policies</h2>" in page.read_text()


def test_scoring_the_expert_records_it_as_privileged(tmp_path):
    out = tmp_path / "run"
    summary = score("scripted", tasks=[TASK], episodes=1, max_steps=3, out=out, progress=False)
    run = json.loads((out / RUN_FILE).read_text())
    assert run["manifest"]["policy"]["privileged"] is True
    assert summary["manifest"]["policy"]["inputs"]["privileged"] is True
    # its table.md sets it apart under the boards' heading
    assert (out / "table.md").read_text().startswith("## Privileged policies\n")


def test_a_runs_table_marks_a_privileged_policy_as_the_boards_do(tmp_path):
    from occbench.eval.summary import PRIVILEGED_WHY

    vision = (fake_run(tmp_path / "v", wins=10) / "table.md").read_text().splitlines()
    oracle = (fake_run(tmp_path / "p", wins=50, privileged=True) / "table.md").read_text()
    assert "rivileged" not in "\n".join(vision)
    assert vision[2].startswith("| fake | 20.0 [11-33] |")  # 10 of 50
    lines = oracle.splitlines()
    assert lines[:3] == ["## Privileged policies", "", PRIVILEGED_WHY + "."]
    assert lines[4].startswith("| Policy |") and lines[6].startswith("| fake | 100.0 [93-100] |")


def test_datasets_keep_the_sim_state_out_of_lerobots_policy_inputs(tmp_path):
    from lerobot.utils.feature_utils import dataset_to_policy_features

    from occbench.collect import scripted_demos
    from occbench.dataset.format import SIM_STATE_KEY, episode_states, open_lerobot
    from occbench.env import OccEnv

    root = tmp_path / "ds"
    scripted_demos(root, TASK, 1, max_steps=4, image_size=64)
    ds = open_lerobot(root)
    policy_inputs = dataset_to_policy_features(ds.meta.features)
    assert SIM_STATE_KEY in ds.meta.features and SIM_STATE_KEY not in policy_inputs
    assert [k for k in policy_inputs if "state" in k] == ["observation.state"]
    states = episode_states(ds, 0)
    assert states.dtype.name == "float64"
    env = OccEnv(TASK, cameras=())
    env.reset(seed=0, options={"init_state": 0})
    for _ in range(10):
        env.step(env.action_space.low * 0 + [0, 0, 0, 0, 0, 0, -1])
    assert (states[0] == env.get_state()).all()  # bit for bit: the exact read path
    assert ds[0][SIM_STATE_KEY].dtype.is_floating_point  # LeRobot's own item is float32
    assert not (ds[0][SIM_STATE_KEY].double().numpy() == states[0]).all()
    env.close()


# -- 4. killing a run kills all of it ---------------------------------------------------


def start_score(out: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "occbench.cli", "score", "--policy", "scripted", "--tasks",
           TASK, "--episodes", "6", "--workers", "2", "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO / "tests")}
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=REPO)  # fmt: skip


def wait_for_episodes(out: Path, proc: subprocess.Popen, n: int = 1, limit: float = 240) -> None:
    t0 = time.time()
    while len(read_records(out)) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.time() - t0 < limit, "no episode finished in time"
        time.sleep(0.2)


@pytest.mark.parametrize(
    "sig",
    [signal.SIGTERM, pytest.param(signal.SIGKILL, marks=pytest.mark.slow)],  # ~15 s each
)
def test_a_killed_score_leaves_no_worker_and_resumes(tmp_path, sig):
    out = tmp_path / "run"
    proc = start_score(out)
    wait_for_episodes(out, proc)
    workers = children(proc.pid)
    assert len(workers) >= 2
    proc.send_signal(sig)
    stdout, _ = proc.communicate(timeout=60)
    if sig == signal.SIGTERM:
        assert proc.returncode == 130
        assert "continue with --resume" in stdout
    else:
        assert proc.returncode == -signal.SIGKILL
    deadline = time.time() + 20
    while any(alive(w) for w in workers) and time.time() < deadline:
        time.sleep(0.2)
    assert not [w for w in workers if alive(w)], "workers outlived their run"
    kept = len(read_records(out))
    assert 1 <= kept < 6
    score("scripted", tasks=[TASK], episodes=6, workers=2, out=out, resume=True,
          progress=False)  # fmt: skip
    assert sorted(r.episode for r in read_records(out)) == list(range(6))


# -- 5. every flag is validated before any work ------------------------------------------


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--episodes", "-3"], "--episodes must be between 1 and 10000, got -3"),
        (["--episodes", "999999999999"], "--episodes must be between 1 and 10000"),
        (["--workers", "0"], "--workers must be between 1 and 256, got 0"),
        (["--max-steps", "0"], "--max-steps must be between 1"),
        (["--step-timeout", "nan"], "--step-timeout must be between"),
        (["--policy-arg", "scale=nan"], "must be float, got 'nan'"),
        (["--seed", "-1"], "--seed must be a whole number from 0 to 2147483647, got -1"),
        (["--seed", "2147483648"], "--seed must be a whole number from 0 to 2147483647"),
        (["--tasks", f"{TASK},scene1_bowl,{TASK}"], f"--tasks names {TASK} more than once"),
        (["--tasks", f"{TASK},occlusion-lite/{TASK}"],
         f"--tasks (as the run records them) names {TASK} more than once"),
    ],  # fmt: skip
)
def test_bad_score_flags_are_one_line_and_nothing_written(tmp_path, capsys, flags, message):
    out = tmp_path / "run"
    argv = ["score", "--policy", "random", "--tasks", TASK, "--out", str(out), *flags]
    assert main(argv) == 2
    assert message in one_line(capsys.readouterr().err)
    assert not out.exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--count", "0"], "--count must be between 1 and 10000, got 0"),
        (["--count", "-5"], "--count must be between 1 and 10000, got -5"),
        (["--count", "10001"], "--count must be between 1 and 10000, got 10001"),
        (["--tasks", f"{TASK},{TASK}"], f"--tasks names {TASK} more than once"),
        (["--tasks", f"occlusion-lite/{TASK},{TASK}"], f"--tasks names {TASK} more than once"),
        (["--tasks", f"{TASK},scene9_moon"], "scene9_moon"),
    ],
)
def test_bad_init_states_flags_are_refused_before_any_file(capsys, monkeypatch, flags, message):
    from occbench.suite import calibrate

    made = []
    monkeypatch.setattr(calibrate, "make_init_states", lambda *a, **k: made.append(a))
    argv = ["init-states", "--tasks", TASK, *flags]
    assert main(argv) == 2
    assert message in one_line(capsys.readouterr().err)
    assert made == []  # nothing generated, no folder made


def test_calibrate_of_a_loose_task_file_is_refused_before_any_file(tmp_path, capsys, monkeypatch):
    from occbench.suite import calibrate

    loose = tmp_path / "loose.bddl"
    shutil.copy(catalog.resolve(TASK), loose)
    made = []
    monkeypatch.setattr(calibrate, "make_init_states", lambda *a, **k: made.append(a))
    assert main(["init-states", "--tasks", str(loose), "--calibrate"]) == 2
    err = one_line(capsys.readouterr().err)
    assert f"{loose}: --calibrate writes max steps into a suite's suite.json" in err
    assert made == [] and list(tmp_path.iterdir()) == [loose]
    calibrate.check_calibratable(TASK)  # a shipped task has its suite.json


def test_a_task_without_init_states_is_refused_before_any_episode(tmp_path, capsys):
    loose = tmp_path / "loose.bddl"
    shutil.copy(catalog.resolve(TASK), loose)
    out = tmp_path / "run"
    argv = ["score", "--policy", "noop", "--tasks", str(loose), "--max-steps", "3", "--out",
            str(out)]  # fmt: skip
    assert main(argv) == 2
    assert f"{loose}: no init states" in one_line(capsys.readouterr().err)
    assert not out.exists() and list(tmp_path.iterdir()) == [loose]


def test_out_that_is_a_file_and_resume_of_nothing_are_refused(tmp_path, capsys):
    afile = tmp_path / "file"
    afile.write_text("x")
    assert main(["score", "--policy", "noop", "--tasks", TASK, "--out", str(afile)]) == 2
    assert "is a file, not a folder" in one_line(capsys.readouterr().err)
    missing = tmp_path / "nothing"
    assert main(["score", "--policy", "noop", "--tasks", TASK, "--out", str(missing),
                 "--resume"]) == 2  # fmt: skip
    assert "holds nothing to resume" in one_line(capsys.readouterr().err)
    assert not missing.exists()


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("/proc/occbench_run", "--out /proc/occbench_run is under /proc, a system folder"),
        ("/sys/occbench_run", "--out /sys/occbench_run is under /sys, a system folder"),
        ("x" * 300, "--out: a name in it is 300 characters; at most 255"),
        ("", "argument --out: an empty path; name a folder"),
    ],
)
def test_an_out_of_the_kernels_empty_or_too_long_is_refused(tmp_path, capsys, monkeypatch, out,
                                                            message):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["score", "--policy", "noop", "--tasks", TASK, "--out", out])
    except SystemExit as exc:  # argparse's own refusal (--out "") exits by itself
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written here (--out "" would be here)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["collect", "--task", TASK, "--device", "scripted", "--image-size", "0"], "--image-size"),
        (["collect", "--task", TASK, "--device", "scripted", "--episodes", "0"], "--episodes"),
        (["collect", "--task", TASK, "--device", "scripted", "--resume"], "nothing to resume"),
        (["replay", "SRC", "--size", "100000"], "--size must be between 16 and 2048"),
        (["replay", "SRC", "--workers", "-1"], "--workers must be between 1 and 256"),
        (["replay", "SRC", "--ring", "nan"], "--ring must be libero or calvin or degrees"),
        (["replay", "SRC", "--ring", "30,inf"], "got '30,inf'"),
    ],
)
def test_bad_collect_and_replay_flags(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    argv = [a if a != "SRC" else str(tmp_path / "src") for a in argv] + ["--out", str(out)]
    assert main(argv) == 2
    assert message in one_line(capsys.readouterr().err)
    assert not out.exists()


def test_large_images_render_up_to_1024():
    from occbench.env import OccEnv

    env = OccEnv(TASK, cameras=("agentview",), image_size=1024)
    obs, _ = env.reset(seed=0)
    assert obs["agentview"].shape == (1024, 1024, 3) and obs["agentview"].std() > 5
    env.close()


# -- 6. no traceback reaches a user -------------------------------------------------------


def test_check_reports_an_inverted_range_and_keeps_the_other_files(tmp_path, capsys):
    text = catalog.resolve(TASK).read_text()
    found = re.search(r"\(cabinet_region .*?\(:ranges \(\(([-\d. ]+)\)\)\)", text)
    x0, y0, x1, y1 = found.group(1).split()
    line = text[: found.start()].count("\n") + 1
    inverted = f"({x1} {y1} {x0} {y0})"
    bad = tmp_path / "inverted.bddl"
    bad.write_text(text.replace(f"({found.group(1)})", inverted))
    assert main(["check", str(bad), TASK]) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    assert f"{bad}:{line}:" in captured.err and f"inverted range {inverted}" in captured.err
    assert "scene2_bowl" in captured.out  # the good file's report is still there


def test_an_absurd_yaw_and_a_huge_file_are_refused_fast(tmp_path, capsys):
    text = catalog.resolve(TASK).read_text()
    bad = tmp_path / "yaw.bddl"
    bad.write_text(text.replace("(3.141592653589793 3.141592653589793)", "(1e6 1e6)"))
    big = tmp_path / "big.bddl"
    big.write_text("(define " + "x" * (10 << 20) + ")")
    t0 = time.perf_counter()
    assert main(["check", str(bad), str(big), "--parse-only"]) == 2
    assert time.perf_counter() - t0 < 5
    err = capsys.readouterr().err
    assert "yaw (1e+06 1e+06) is beyond +-2 pi" in err and "larger than 1024 KiB" in err


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        ("os:system", "is a builtin_function_or_method, not a class"),
        ("fake_policies:not_a_class", "not a class"),
        ("fake_policies:FailsToStart", "failed to start: RuntimeError: no weights here"),
        ("fake_policies:NeedsMissingCamera", "cameras ['the_moon'] that no occbench scene has"),
        ("no.such.module:X", "cannot import policy"),
        ("random --policy-arg scale=-1e300", "scale must be between 0 and 1, got -1e+300"),
        ("fake_policies:ExitsInInit", "failed to start: SystemExit: 0"),
        ("fake_policies:ExitsInInit --isolation none", "failed to start: SystemExit: 0"),
        ("fake_policies:NeedsADict", "its needs is a dict, not a occbench.policies.base.Needs"),
        ("fake_policies:NeedsOneString", "Needs(cameras='agentview') is one string"),
        (
            "fake_policies:UnsupportedRaises",
            "its unsupported('scene2_bowl') failed: RuntimeError: cannot tell",
        ),
    ],
)
def test_bad_policies_are_refused_before_any_episode(tmp_path, capsys, policy, message):
    out = tmp_path / "run"
    assert main(["score", "--policy", *policy.split(), "--tasks", TASK, "--out", str(out)]) == 2
    assert message in one_line(capsys.readouterr().err)
    assert not out.exists()


def test_a_minimal_policy_runs_with_the_documented_defaults(tmp_path):
    out = tmp_path / "run"
    summary = score("fake_policies:Minimal", tasks=[TASK], episodes=1, max_steps=3, out=out,
                    progress=False)  # fmt: skip
    (record,) = read_records(out)
    assert record.error is None and record.steps == 3
    assert list(summary["manifest"]["policy"]["inputs"]["cameras"]) == ["agentview", "wrist"]


# -- 7. errors are never hidden behind a number ------------------------------------------


@pytest.mark.parametrize(
    ("out", "message"),
    [
        (OPEN_ACTION + 1j, "the policy's action must be real numbers, got dtype complex128"),
        (["0"] * 7, "got dtype <U1"),
        (np.full(7, np.nan), "NaN or infinite"),
    ],
)
def test_a_complex_text_or_nan_action_costs_its_episode_not_its_imaginary_part(out, message):
    from occbench.eval.episode import check_action

    with pytest.raises(ValueError, match=re.escape(message)):
        check_action(out)
    assert check_action(OPEN_ACTION)[0].tolist() == OPEN_ACTION.tolist()


def test_episode_extras_of_numpy_values_are_written_as_numbers_or_cost_the_episode():
    from occbench.eval.episode import plain_extra

    extra = {"x": np.float32(1.5), "n": np.int64(3), "b": np.bool_(True), "a": np.arange(2)}
    plain = plain_extra(extra)
    assert plain == {"x": 1.5, "n": 3, "b": True, "a": [0, 1]} and type(plain["n"]) is int
    record = EpisodeRecord(TASK, 0, 0, 0, False, 3, 0.1, {}, None, extra=plain)
    assert json.loads(json.dumps(record.as_json()))["x"] == 1.5  # the parent writes it
    with pytest.raises(TypeError, match="episode_extra.. returned a object, not JSON data"):
        plain_extra({"o": object()})
    with pytest.raises(TypeError, match="returned a list, not a dict"):
        plain_extra([("x", 1)])


def test_episode_errors_are_counted_and_named(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["score", "--policy", "fake_policies:Raising", "--tasks", TASK, "--episodes", "2",
            "--max-steps", "6", "--out", str(out)]  # fmt: skip
    assert main(argv) == 1  # every episode ended in an error
    err = capsys.readouterr().err
    assert "2 episodes ended in errors" in err and "2 x RuntimeError: boom" in err


def test_the_expert_on_a_task_without_a_plan_is_refused_up_front(tmp_path, capsys):
    task = str(REPO / "tests/data/bddl/predicates_scene.bddl")
    out = tmp_path / "run"
    argv = ["score", "--policy", "scripted", "--tasks", task, "--max-steps", "5", "--out", str(out)]
    assert main(argv) == 2
    assert "the scripted expert has no plan for" in one_line(capsys.readouterr().err)
    assert not out.exists()
