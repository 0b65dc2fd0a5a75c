"""A scored policy runs in its own process: it sees observations, returns actions, and
cannot change the env it is scored on (issue 28, point 1, first case)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from occbench.cli import main
from occbench.eval import wire
from occbench.eval.runner import read_records
from occbench.eval.score import score

TASK = "scene2_bowl"
FAST = dict(tasks=[TASK], max_steps=4, progress=False)
OPEN = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


class PatchesStep:
    """The issue's forgery: patch ``OccEnv.step`` in ``reset()`` so every step succeeds."""

    def reset(self, task):
        from occbench.env import OccEnv

        real = OccEnv.step

        def step(env, action):
            obs, reward, _, truncated, info = real(env, action)
            return obs, reward, True, truncated, {**info, "success": True}

        OccEnv.step = step

    def act(self, observation):
        return OPEN


class WalksTheStack:
    """Looks for the env in its callers' frames (the issue's second way in)."""

    def reset(self, task):
        self.found = False

    def act(self, observation):
        from occbench.env import OccEnv

        frame = sys._getframe(1)
        while frame is not None:
            if any(isinstance(v, OccEnv) for v in frame.f_locals.values()):
                self.found = True
            frame = frame.f_back
        return OPEN

    def episode_extra(self):
        return {"found_env": self.found}


class RaisesInAct:
    """Fails in its own process, in episode 0 only."""

    def reset(self, task):
        self.episode = task.init_index

    def act(self, observation):
        if self.episode == 0:
            raise ValueError("no weights for this task")
        return OPEN


class FailsInWorker:
    """Starts in the scoring process, fails in a worker (a GPU or a file only the parent has)."""

    def __init__(self):
        import multiprocessing

        if multiprocessing.parent_process() is not None:
            raise RuntimeError("no GPU in this worker")

    def reset(self, task):
        pass

    def act(self, observation):
        return OPEN


class InterruptsInAct(RaisesInAct):
    def act(self, observation):
        raise KeyboardInterrupt("pressed inside act")


def _run(tmp_path, policy, isolation="auto", episodes=1):
    out = tmp_path / f"run_{isolation}"
    summary = score(f"test_isolation:{policy}", episodes=episodes, out=out, isolation=isolation,
                    **FAST)  # fmt: skip
    run = json.loads((out / "run.json").read_text())
    return sorted(read_records(out), key=lambda r: r.episode), summary, run


def test_a_policy_that_patches_the_env_in_reset_does_not_succeed_when_isolated(tmp_path):
    (forged,), summary, run = _run(tmp_path, "PatchesStep", isolation="none")
    assert forged.success is True and forged.steps == 1  # the forgery works in the env's process
    assert run["manifest"]["policy"]["isolation"] == "none"

    (record,), summary, run = _run(tmp_path, "PatchesStep")
    assert record.success is False and record.error is None and record.steps == 4
    assert summary["tasks"][TASK]["successes"] == 0
    assert run["manifest"]["policy"]["isolation"] == "process"
    assert run["settings"]["isolation"] == "process"
    assert summary["manifest"]["policy"]["isolation"] == "process"


def test_a_policy_walking_its_callers_frames_finds_no_env_when_isolated(tmp_path):
    (inside,), _, _ = _run(tmp_path, "WalksTheStack", isolation="none")
    (isolated,), _, _ = _run(tmp_path, "WalksTheStack", isolation="process")
    assert inside.extra["found_env"] is True
    assert isolated.extra == {"found_env": False}


def test_a_policy_raising_in_its_own_process_costs_that_episode_with_its_reason(tmp_path):
    records, summary, _ = _run(tmp_path, "RaisesInAct", episodes=2)
    assert records[0].error == "ValueError: no weights for this task"
    assert records[0].success is False and records[0].steps == 0
    assert records[1].error is None and records[1].steps == 4
    assert summary["tasks"][TASK]["errors"] == 1


def test_a_keyboard_interrupt_in_act_is_that_episodes_error_not_a_dead_worker(tmp_path):
    (record,), _, _ = _run(tmp_path, "InterruptsInAct")
    assert record.error == "KeyboardInterrupt: pressed inside act"


def test_a_privileged_policy_runs_in_the_envs_process_and_process_is_refused(tmp_path, capsys):
    _, _, run = _run(tmp_path, "PatchesStep", isolation="none")
    out = tmp_path / "expert"
    code = main(["score", "--policy", "scripted", "--tasks", TASK, "--max-steps", "2",
                 "--episodes", "1", "--isolation", "process", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "reads the live simulation" in err and "--isolation auto or none" in err
    assert not (out / "run.json").exists()
    score("scripted", episodes=1, out=out, **FAST)
    manifest = json.loads((out / "run.json").read_text())["manifest"]
    assert manifest["policy"]["isolation"] == "none" and manifest["policy"]["privileged"] is True


def test_a_policy_that_fails_to_start_in_its_own_process_is_one_line(tmp_path, capsys):
    code = main(["score", "--policy", "fake_policies:FailsToStart", "--tasks", TASK,
                 "--out", str(tmp_path / "r")])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "fake_policies:FailsToStart" in err and "RuntimeError: no weights here" in err
    assert not (tmp_path / "r" / "run.json").exists()


def test_a_policy_that_fails_only_in_the_worker_stops_the_run_with_its_reason(tmp_path, capsys):
    out = tmp_path / "r"
    code = main(["score", "--policy", "test_isolation:FailsInWorker", "--tasks", TASK,
                 "--episodes", "1", "--max-steps", "2", "--isolation", "none",
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "Traceback" not in "\n".join(err)
    assert "the policy failed to start in a worker: policy 'test_isolation:FailsInWorker' " \
        "failed to start: RuntimeError: no GPU in this worker" in err[-1]  # fmt: skip
    assert "worker died" not in err[-1] and read_records(out) == []


# -- the wire format: numbers in, numbers out, never code --------------------------------


def test_wire_round_trips_arrays_and_json_data():
    msg = {
        "obs": {
            "agentview": np.arange(12, dtype=np.uint8).reshape(2, 2, 3),
            "state": np.linspace(0, 1, 8),
        },
        "n": np.int64(3),
        "t": (1, "a", None, True),
    }
    out = wire.decode(wire.encode(msg))
    assert out["obs"]["agentview"].dtype == np.uint8 and out["obs"]["agentview"].shape == (2, 2, 3)
    assert np.array_equal(out["obs"]["agentview"], msg["obs"]["agentview"])
    assert np.array_equal(out["obs"]["state"], msg["obs"]["state"])
    assert out["n"] == 3 and type(out["n"]) is int and out["t"] == [1, "a", None, True]
    out["obs"]["state"][0] = 5.0  # a policy may write into what it is given


def test_wire_carries_no_objects_either_way():
    with pytest.raises(wire.WireError, match="dtype object"):
        wire.encode({"a": np.array([print], dtype=object)})
    with pytest.raises(wire.WireError, match="a builtin_function_or_method cannot be sent"):
        wire.encode({"a": print})
    forged = json.dumps({"a": {wire.ARRAY_KEY: ["|O", [1], 8]}}).encode()
    with pytest.raises(wire.WireError, match="dtype object"):
        wire.decode(len(forged).to_bytes(4, "big") + forged + b"\0" * 8)
    short = json.dumps({"a": {wire.ARRAY_KEY: ["<f8", [4], 32]}}).encode()
    with pytest.raises(wire.WireError, match="sizes do not add up"):
        wire.decode(len(short).to_bytes(4, "big") + short + b"\0" * 8)


def test_a_killed_isolated_run_leaves_no_worker_and_no_policy_process(tmp_path):
    import os
    import signal
    import subprocess
    import time

    from test_honest import alive, children, wait_for_episodes

    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    proc = subprocess.Popen(
        [sys.executable, "-m", "occbench.cli", "score", "--policy", "random", "--tasks", TASK,
         "--episodes", "6", "--max-steps", "30", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
    )  # fmt: skip
    try:
        wait_for_episodes(out, proc)
        family = children(proc.pid)
        hosts = [p for p in family if b"policy_host" in Path(f"/proc/{p}/cmdline").read_bytes()]
        assert len(hosts) == 1 and len(family) >= 2  # the worker and its policy's process
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    deadline = time.time() + 20
    while any(alive(p) for p in family) and time.time() < deadline:
        time.sleep(0.2)
    assert not [p for p in family if alive(p)], "a worker or a policy process outlived its run"
