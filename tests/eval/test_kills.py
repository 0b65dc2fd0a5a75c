"""A killed or interrupted ``occbench score`` leaves nothing alive (issue 28, point 2).

``kill -9`` while the workers are still importing (before they could tie themselves to
their run, were the tie in their own code) and while a worker starts its policy's own
process; Ctrl-C to the whole process group, as a terminal sends it.
"""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from processes import assert_all_end, children, cmdline, output, spawned, start, wait_until

from occbench.eval.runner import read_records

TASK = "scene2_bowl"
REPO = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))


def start_score(out: Path, policy: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "occbench.cli", "score", "--policy", policy, "--tasks", TASK,
           "--episodes", "4", "--workers", "2", "--max-steps", "20", "--out", str(out)]  # fmt: skip
    return start(cmd, out.with_name("log"), env=ENV, cwd=REPO)


def policy_hosts(pid: int) -> set[int]:
    """The policy processes that the workers of ``pid`` started."""
    workers = spawned(pid)
    return {c for w in workers for c in children(w) if "policy_host" in cmdline(c)}


@pytest.mark.slow  # a score run up to its workers: ~20 s on 2 busy cores
def test_kill_9_while_the_workers_import_leaves_no_worker_and_no_resource_tracker(tmp_path):
    proc = start_score(tmp_path / "run", "scripted")
    try:
        wait_until(lambda: len(spawned(proc.pid)) == 2, 300, "two workers", proc)
        family = children(proc.pid)  # the workers and multiprocessing's resource tracker
    finally:
        proc.kill()
        proc.wait()
    assert any("resource_tracker" in cmdline(p) for p in family) and len(family) >= 3
    assert_all_end(family, 3.0)


@pytest.mark.slow  # ~30 s
def test_kill_9_while_a_worker_starts_its_policys_process_leaves_neither(tmp_path):
    proc = start_score(tmp_path / "run", "random")  # isolated: a policy process per worker
    try:
        wait_until(lambda: policy_hosts(proc.pid), 300, "policy process under a worker", proc)
        family = children(proc.pid)
    finally:
        proc.kill()
        proc.wait()
    assert_all_end(family, 3.0)


@pytest.mark.slow  # ~40 s
def test_ctrl_c_ends_with_the_interrupted_line_and_no_workers_traceback(tmp_path):
    out = tmp_path / "run"
    proc = start_score(out, "scripted")
    try:
        wait_until(lambda: read_records(out), 300, "episode recorded", proc)
        family = children(proc.pid)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal does: the whole group
        proc.wait(timeout=120)
    finally:
        proc.kill()
    stdout, stderr = output(out.with_name("log"))
    assert proc.returncode == 130
    assert f"episodes are recorded in {out}; continue with --resume" in stdout
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert_all_end(family, 3.0)
