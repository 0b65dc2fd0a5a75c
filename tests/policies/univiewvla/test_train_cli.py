"""``occbench train`` as a user runs it (issue 18.4): through the CLI, and under torchrun."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from occbench.cli import main
from occbench.collect import CollectConfig, collect
from occbench.replay import ReplayConfig, replay

TASK = "scene2_bowl"
REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def ring_data(tmp_path_factory) -> Path:
    """One 12-step scripted episode of scene2_bowl, replayed from the LIBERO ring."""
    root = tmp_path_factory.mktemp("traincli")
    collect(CollectConfig(task=TASK, out=root / "demo", device="scripted", episodes=1,
                          view="none", max_steps=12, keep_timeouts=True))  # fmt: skip
    assert not replay(ReplayConfig(root / "demo", root / "ring"), progress=False).failed
    return root / "ring"


def args(data, out, *extra):
    return ["train", "--policy", "univiewvla", "--dataset", str(data), "--stage", "tokenizer",
            "--out", str(out), "--steps", "2", "--threads", "1", *extra]  # fmt: skip


@pytest.mark.slow  # a dataset collected and ring-replayed, then training: ~80 s
def test_train_through_the_cli_writes_a_checkpoint_and_its_record(ring_data, tmp_path, capsys):
    from occbench.policies.univiewvla.checkpoint import load_checkpoint

    out = tmp_path / "ckpt"
    assert main(args(ring_data, out)) == 0
    line = capsys.readouterr().out
    assert line.startswith("univiewvla tokenizer: 2 steps in ") and f"wrote {out}" in line
    info = json.loads((out / "training.json").read_text())
    stage = info["stages"]["tokenizer"]
    assert stage["steps"] == 2 and stage["processes"] == 1 and stage["global_batch"] == 4
    assert info["episodes"] == 1 and info["frames"] == 12
    assert load_checkpoint(out) is not None
    assert (out / "loss_tokenizer.png").stat().st_size > 1000


def test_train_on_a_missing_dataset_is_one_line(tmp_path, capsys):
    assert main(args(tmp_path / "no_such_dataset", tmp_path / "x")) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and "Traceback" not in err[0]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # two torch processes start and train: ~a minute on 2 busy cores
def test_train_under_torchrun_with_two_cpu_processes(ring_data, tmp_path):
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
           "--master_addr", "127.0.0.1", "--master_port", str(_free_port()),
           "-m", "occbench.cli", *args(ring_data, out, "--seed", "0")]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=env, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    lines = [x for x in run.stdout.splitlines() if x.startswith("univiewvla tokenizer:")]
    assert len(lines) == 1  # rank 0 alone reports
    stage = json.loads((out / "training.json").read_text())["stages"]["tokenizer"]
    assert stage["processes"] == 2 and stage["global_batch"] == 4
    assert stage["batch_per_process"] == 2 and stage["steps"] == 2
