"""Crash safety of a real ``occbench replay`` process SIGKILLed mid-way (issue 18.5).

Killed once its first episode's fragment is whole (the next one being rendered), then
``--resume``d in a new process: the dataset must equal an uninterrupted replay's, record
for record and column for column, and verify.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from occbench.collect import scripted_demos
from occbench.dataset import sidecar
from occbench.dataset.format import episode_columns, open_lerobot
from occbench.replay.fragment import RECORD_FILE, fragment_dir
from occbench.replay.run import parts_dir
from occbench.replay.verify import verify_dataset

TASK = "scene2_bowl"
REPO = Path(__file__).resolve().parents[2]
EPISODES = 3


def replay(src: Path, out: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "occbench.cli", "replay", str(src), "--out", str(out),
           "--size", "48", *extra]  # fmt: skip
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=REPO, env={**os.environ, "HF_HUB_OFFLINE": "1"})  # fmt: skip


@pytest.mark.slow  # three replay processes: minutes on 2 busy cores
def test_replay_killed_mid_way_resumes_to_the_uninterrupted_dataset(tmp_path):
    src = tmp_path / "src"
    scripted_demos(src, TASK, EPISODES, max_steps=6, image_size=48)
    out = tmp_path / "killed"
    parts = parts_dir(out)
    proc = replay(src, out)
    t0 = time.monotonic()
    try:
        while not (fragment_dir(parts, 0) / RECORD_FILE).is_file():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() - t0 < 300, "no fragment in time"
            time.sleep(0.005)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    whole = [i for i in range(EPISODES) if (fragment_dir(parts, i) / RECORD_FILE).is_file()]
    assert 0 in whole and len(whole) < EPISODES and not out.exists()  # killed mid-way
    resumed = replay(src, out, "--resume")
    _, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert not parts.exists()
    straight = replay(src, tmp_path / "whole")
    _, err = straight.communicate(timeout=600)
    assert straight.returncode == 0, err
    a, b = sidecar.read_episodes(out), sidecar.read_episodes(tmp_path / "whole")
    assert len(a) == len(b) == EPISODES
    for ra, rb in zip(a, b, strict=True):
        ra.pop("recorded_at", None), rb.pop("recorded_at", None)
        assert ra == rb, ra["episode_index"]
    keys = ["sim_state", "action", "observation.state"]
    da, db = open_lerobot(out), open_lerobot(tmp_path / "whole")
    for ep in range(EPISODES):
        ca, cb = episode_columns(da, ep, keys), episode_columns(db, ep, keys)
        for k in keys:
            np.testing.assert_array_equal(ca[k], cb[k])
    assert all(r.ok for r in verify_dataset(out))
