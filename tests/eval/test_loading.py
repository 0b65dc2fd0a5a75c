"""Loading is charged to the load timeout, not the step timeout; a policy that fails only in
a worker, or raises KeyboardInterrupt, is recorded with its reason (issue 28, point 5)."""

import multiprocessing
import os
import time
from pathlib import Path

import numpy as np
import pytest

from occbench.eval import runner
from occbench.eval.runner import RunError, read_records
from occbench.eval.score import ScoreConfig, score

TASK = "scene2_bowl"
FAST = dict(tasks=[TASK], episodes=1, max_steps=3, progress=False)
OPEN = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


def in_a_worker() -> bool:
    """Whether this runs in a scoring worker or in the policy process a worker started
    (not in the scoring process, nor in the policy process it starts to check a policy)."""
    if multiprocessing.parent_process() is not None:
        return True
    return b"--multiprocessing-fork" in Path(f"/proc/{os.getppid()}/cmdline").read_bytes()


class SlowToLoad:
    """Takes ``LOAD_S`` seconds to build in a worker (weights to read), then plays at once."""

    LOAD_S = 8.0

    def __init__(self):
        if in_a_worker():
            time.sleep(self.LOAD_S)

    def reset(self, task):
        pass

    def act(self, observation):
        return OPEN


class FailsUnderAWorker(SlowToLoad):
    def __init__(self):
        if in_a_worker():
            raise RuntimeError("no GPU under this worker")


class InterruptsInInit(SlowToLoad):
    def __init__(self):
        if in_a_worker():
            raise KeyboardInterrupt("pressed while loading")


class InterruptsInAct(SlowToLoad):
    def __init__(self):
        pass

    def act(self, observation):
        raise KeyboardInterrupt("pressed inside act")


@pytest.fixture()
def short_grace(monkeypatch):
    """A hung step is declared after step timeout + 5 s (not + 30 s): loads longer than that
    would be lost if they were charged to the step timeout."""
    monkeypatch.setattr(runner, "HANG_GRACE_S", 5.0)


def test_a_policy_slower_to_load_than_the_step_limit_scores_normally(tmp_path, short_grace):
    out = tmp_path / "run"
    score("test_loading:SlowToLoad", out=out, step_timeout=0.5, isolation="process", **FAST)
    (record,) = read_records(out)
    assert (record.error, record.steps) == (None, 3)


def test_a_policy_slower_than_the_load_timeout_stops_the_run_naming_it(tmp_path, short_grace):
    out = tmp_path / "run"
    with pytest.raises(RunError) as caught:
        score("test_loading:SlowToLoad", out=out, load_timeout=2.0, isolation="none", **FAST)
    assert "longer than the load timeout (2 s) to load" in str(caught.value)
    assert "raise --load-timeout" in str(caught.value) and "--resume" in str(caught.value)
    assert read_records(out) == []


def test_the_load_timeout_is_not_part_of_the_protocol_and_is_checked():
    assert "load_timeout" not in runner.RunSettings("p").protocol()
    assert ScoreConfig("random").load_timeout == runner.LOAD_TIMEOUT_S == 600.0
    with pytest.raises(ValueError, match="--load-timeout must be between"):
        ScoreConfig("random", load_timeout=0.0)


NO_GPU = "'test_loading:FailsUnderAWorker' failed to start: RuntimeError: no GPU under this worker"


@pytest.mark.parametrize(
    ("policy", "isolation", "reason"),
    [
        ("FailsUnderAWorker", "process", f"in a worker: policy {NO_GPU}"),
        ("InterruptsInInit", "none", "in a worker: KeyboardInterrupt: pressed while loading"),
    ],
)
def test_a_policy_failing_only_in_a_worker_stops_the_run_with_its_reason(
    tmp_path, policy, isolation, reason
):
    out = tmp_path / "run"
    with pytest.raises(RunError) as caught:
        score(f"test_loading:{policy}", out=out, isolation=isolation, **FAST)
    message = str(caught.value)
    assert "the policy failed to start in a worker: " in message and reason in message
    assert "worker died" not in message and read_records(out) == []


@pytest.mark.parametrize("isolation", ["none", "process"])
def test_a_keyboard_interrupt_in_act_is_that_episodes_error(tmp_path, isolation):
    out = tmp_path / "run"
    score("test_loading:InterruptsInAct", out=out, isolation=isolation, **FAST)
    (record,) = read_records(out)
    assert record.error == "KeyboardInterrupt: pressed inside act"
