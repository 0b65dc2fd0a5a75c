"""Crash safety of a real ``occbench collect`` process killed *during* a save (issue 18.5).

The process is polled until the save's journal appears (LeRobot is rewriting the dataset
then), SIGKILLed, resumed with ``--resume``, and the result compared with an uninterrupted
run: the same episodes, the same frames (sha256), states and actions, bit for bit.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from occbench.dataset.format import episode_states, open_lerobot
from occbench.dataset.journal import JOURNAL
from occbench.dataset.sidecar import read_episodes

TASK = "scene2_bowl"
REPO = Path(__file__).resolve().parents[2]
ARGS = ["--task", TASK, "--device", "scripted", "--episodes", "2", "--view", "none",
        "--image-size", "48"]  # fmt: skip


def collect(out: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "occbench.cli", "collect", *ARGS, "--out", str(out), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO, env={**os.environ, "HF_HUB_OFFLINE": "1"})  # fmt: skip


def kill_during_a_save(out: Path, limit: float = 240) -> None:
    """Start a collect, SIGKILL it while the journal of a save exists; retried on a race."""
    for _ in range(3):
        proc = collect(out)
        t0 = time.monotonic()
        try:
            while not (out / JOURNAL).exists():
                assert proc.poll() is None, proc.communicate()
                assert time.monotonic() - t0 < limit, "no save started in time"
                time.sleep(0.001)
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        if (out / JOURNAL).exists():  # killed inside the save, as wanted
            return
        import shutil

        shutil.rmtree(out)  # the save finished between the poll and the kill: again
    raise AssertionError("could not kill collect inside a save in 3 tries")


def summary_of(root: Path):
    ds = open_lerobot(root)
    records = read_episodes(root)
    return {
        r["episode_index"]: (r["frame_sha256"], r["length"], r["success"],
                             episode_states(ds, r["episode_index"]).tobytes())
        for r in records
    }, ds.num_episodes  # fmt: skip


@pytest.mark.slow  # three collect processes of whole expert episodes: minutes on 2 busy cores
def test_collect_killed_during_a_save_resumes_to_the_uninterrupted_dataset(tmp_path):
    killed = tmp_path / "killed"
    kill_during_a_save(killed)
    saved_before = len(read_episodes(killed))
    assert saved_before < 2
    resumed = collect(killed, "--resume")
    out, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert "rolled back" in out + err  # the cut save was undone, not trusted
    assert not (killed / JOURNAL).exists()
    whole = tmp_path / "whole"
    straight = collect(whole)
    _, err = straight.communicate(timeout=600)
    assert straight.returncode == 0, err
    got, n_got = summary_of(killed)
    want, n_want = summary_of(whole)
    assert n_got == n_want == 2 and sorted(got) == [0, 1]
    for i in range(2):
        assert got[i] == want[i], f"episode {i} differs from the uninterrupted run"
    # and LeRobot reads the same actions from both
    a = open_lerobot(killed).hf_dataset["action"]
    b = open_lerobot(whole).hf_dataset["action"]
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
