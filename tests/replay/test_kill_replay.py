"""A killed or interrupted ``occbench replay`` leaves no worker writing into the fragments
folder that ``--resume`` reuses, and ends with its "interrupted" line (issue 28, point 2)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from processes import assert_all_end, children, output, spawned, start, wait_until

from occbench.collect import scripted_demos
from occbench.replay.run import parts_dir

TASK = "scene2_bowl"
REPO = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, HF_HUB_OFFLINE="1", PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
INTERRUPTED = "interrupted: the episodes replayed so far are kept; continue with --resume"


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    src = tmp_path_factory.mktemp("kills") / "src"
    scripted_demos(src, TASK, 4, max_steps=6, image_size=48)
    return src


def start_replay(src: Path, out: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "occbench.cli", "replay", str(src), "--out", str(out),
           "--size", "48", "--workers", "2"]  # fmt: skip
    return start(cmd, out.with_name("log"), env=ENV, cwd=REPO)


def files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.slow  # the dataset, then a replay up to its workers: ~1 min on 2 busy cores
def test_kill_9_leaves_no_worker_writing_into_the_parts_folder(demos, tmp_path):
    out = tmp_path / "new"
    proc = start_replay(demos, out)
    try:
        wait_until(lambda: len(spawned(proc.pid)) == 2, 300, "two workers", proc)
        time.sleep(3)  # the moment: the workers are importing or loading
        family = children(proc.pid)
    finally:
        proc.kill()
        proc.wait()
    assert_all_end(family, 3.0)
    before = files(parts_dir(out))
    time.sleep(5)
    assert files(parts_dir(out)) == before  # nothing appears once the run is dead


@pytest.mark.slow  # ~1 min each
@pytest.mark.parametrize("to_group", [False, True], ids=["SIGTERM", "Ctrl-C"])
def test_sigterm_and_ctrl_c_end_with_the_interrupted_line_and_no_traceback(demos, tmp_path,
                                                                           to_group):  # fmt: skip
    out = tmp_path / "new"
    proc = start_replay(demos, out)
    try:
        wait_until(lambda: len(spawned(proc.pid)) == 2, 300, "two workers", proc)
        time.sleep(3)
        family = children(proc.pid)
        if to_group:
            os.killpg(proc.pid, signal.SIGINT)  # what a terminal does: the whole group
        else:
            proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
    finally:
        proc.kill()
    stdout, stderr = output(out.with_name("log"))
    assert proc.returncode == 130, stderr
    assert INTERRUPTED in stdout
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert_all_end(family, 3.0)
