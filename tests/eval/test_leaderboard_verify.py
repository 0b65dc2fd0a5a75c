"""``occbench leaderboard verify``: a forgery consistent in every file is caught by playing
its episodes again (issue 28.1); an honest run, and the committed expert row, agree."""

import json
import re

import pytest

from occbench.cli import main
from occbench.eval import integrity, verify
from occbench.eval.episode import EpisodeRecord
from occbench.eval.integrity import SubmissionError
from occbench.eval.leaderboard import leaderboard_root
from occbench.eval.runner import EPISODES_FILE, RUN_FILE, read_records
from occbench.eval.score import score

TASK = "scene2_bowl"


@pytest.fixture(scope="module")
def honest(tmp_path_factory):
    """A real run: the random policy (seeded per episode), 3 episodes of 6 steps."""
    out = tmp_path_factory.mktemp("verify") / "run"
    score("random", tasks=[TASK], episodes=3, max_steps=6, out=out, progress=False)
    return out


def _forge(run, tmp_path):
    """The run with episode 1 turned into a success in 4 steps, its goal atoms true: a
    record a real run could have made, so the board's own checks accept it."""
    forged = tmp_path / "forged"
    forged.mkdir()
    (forged / RUN_FILE).write_bytes((run / RUN_FILE).read_bytes())
    records = read_records(run)
    for r in records:
        if r.episode == 1:
            r.success, r.steps, r.subgoals = True, 4, dict.fromkeys(r.subgoals, True)
    (forged / EPISODES_FILE).write_text("".join(json.dumps(r.as_json()) + "\n" for r in records))
    settings = json.loads((forged / RUN_FILE).read_text())["settings"]
    integrity.check_records(forged, integrity.read_records(forged), settings, [TASK])
    return forged


def test_an_honest_run_played_again_agrees(honest, capsys):
    assert main(["leaderboard", "verify", str(honest), "--episodes", "3", "--seed", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [
        f"{TASK} episode {i} (init state {i}, seed {i}): recorded failure in 6 steps, re-run "
        "failure in 6 steps: agrees"
        for i in range(3)
    ] + [f"3 of 3 episodes played again agree with {honest} (sample seed 0: --seed 0 draws "
         "them again)"]  # fmt: skip


def test_a_consistent_forgery_differs_when_played_again(honest, tmp_path, capsys):
    forged = _forge(honest, tmp_path)
    assert main(["leaderboard", "verify", str(forged), "--episodes", "3", "--seed", "0"]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[1] == (f"{TASK} episode 1 (init state 1, seed 1): recorded success in 4 steps, "
                      "re-run failure in 6 steps: DIFFERS")  # fmt: skip
    assert out[0].endswith(": agrees") and out[2].endswith(": agrees")
    assert out[3].startswith(f"2 of 3 episodes played again agree with {forged}; 1 differ")


def test_the_sample_is_drawn_by_its_seed_successes_first_never_an_error():
    # episodes 0-9: odd ones ended in an error; 0, 2, 4 succeeded
    records = [EpisodeRecord(TASK, i, i, i, i in (0, 2, 4), 6, 0.1, {},
                             "boom" if i % 2 else None) for i in range(10)]  # fmt: skip
    drawn = verify.pick(records, 2, seed=7)
    assert [r.episode for r in drawn] == [r.episode for r in verify.pick(records, 2, seed=7)]
    assert len(drawn) == 2 and all(r.success for r in drawn)
    four = verify.pick(records, 4, seed=7)
    assert sorted(r.episode for r in four[:3]) == [0, 2, 4] and four[3].episode in (6, 8)
    assert sorted(r.episode for r in verify.pick(records, 99, seed=1)) == [0, 2, 4, 6, 8]


def test_a_run_on_other_task_files_cannot_be_played_again(honest, tmp_path, capsys):
    run = tmp_path / "other"
    run.mkdir()
    doc = json.loads((honest / RUN_FILE).read_text())
    doc["manifest"]["task_sha256"][TASK] = "ab" * 32
    (run / RUN_FILE).write_text(json.dumps(doc))
    (run / EPISODES_FILE).write_bytes((honest / EPISODES_FILE).read_bytes())
    assert main(["leaderboard", "verify", str(run)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and re.fullmatch(
        f"{run}: {TASK}'s task_sha256 is abababababab in the run, [0-9a-f]{{12}} today: its "
        "episodes cannot be played again here",
        err[0],
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--episodes", "0"], "--episodes is 0; verify plays 1 or more episodes"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_verify_flags_are_one_line(honest, capsys, argv, message):
    assert main(["leaderboard", "verify", str(honest), *argv]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(message), err


def test_a_path_that_is_no_run_or_row_is_one_line(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("hi")
    assert main(["leaderboard", "verify", str(tmp_path / "notes.txt")]) == 2
    assert capsys.readouterr().err == (
        f"{tmp_path / 'notes.txt'}: neither a run folder nor a board row "
        "(submissions/<name>.json)\n"
    )
    with pytest.raises(SubmissionError, match="no run.json$"):
        verify.verify(tmp_path)


@pytest.mark.slow
def test_the_committed_expert_row_replays_exactly():
    """Two episodes of the lite board's expert row, successes, played again step for step."""
    row = leaderboard_root() / "submissions" / "scripted-expert-privileged.json"
    checks, seed = verify.verify(row, episodes=2, seed=3)
    assert seed == 3 and [c.agrees for c in checks] == [True, True]
    assert all(c.recorded[0] for c in checks)  # successes, not only failures at max steps


def test_a_stopped_verify_is_one_line_exit_130_and_leaves_no_worker(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    row = leaderboard_root() / "submissions" / "scripted-expert-privileged.json"
    cmd = [sys.executable, "-m", "occbench.cli", "leaderboard", "verify", str(row),
           "--episodes", "6", "--seed", "1"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), cwd=tmp_path)  # fmt: skip
    kids: list[str] = []
    deadline = time.time() + 120
    while not kids and time.time() < deadline:  # the worker spawned: an episode is under way
        assert proc.poll() is None, proc.communicate()
        kids = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
        time.sleep(0.2)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == (
        "interrupted: verify stopped before every episode was played again; nothing was written"
    )
    deadline = time.time() + 20
    while any(Path(f"/proc/{k}").exists() for k in kids) and time.time() < deadline:
        time.sleep(0.2)
    assert not [k for k in kids if Path(f"/proc/{k}").exists()], "a worker outlived verify"
