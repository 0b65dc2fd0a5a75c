"""The LeRobot async-inference client against LeRobot's own policy server and a tiny ACT."""

import json
import os
import pickle
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("grpc")

from lerobot_tiny import CHUNK, TASK, collect_dataset, train_act  # noqa: E402

from occbench.cli import main  # noqa: E402
from occbench.eval.runner import read_records  # noqa: E402
from occbench.policies import registry  # noqa: E402

CLIENT = "lerobot_server" if "lerobot_server" in registry.entry_points() else (
    "occbench.policies.servers.lerobot_async:LeRobotServerPolicy")  # fmt: skip


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def act_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("lerobot_server")
    return train_act(collect_dataset(root / "data"), root / "act")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    port = free_port()
    cwd = tmp_path_factory.mktemp("server")  # its logs/ folder
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    proc = subprocess.Popen(
        [sys.executable, "-m", "lerobot.async_inference.policy_server", "--host=127.0.0.1",
         f"--port={port}", "--fps=20", "--inference_latency=0", "--obs_queue_timeout=10"],
        cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline:
        assert proc.poll() is None, "LeRobot's policy server exited"
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            time.sleep(0.5)
    yield port
    proc.kill()
    proc.wait()


def args(port, out, act_dir, *extra):
    return ["score", "--policy", CLIENT, "--policy-arg", "host=127.0.0.1",
            "--policy-arg", f"port={port}", "--policy-arg", f"path={act_dir}",
            "--policy-arg", "image_size=64", "--policy-arg", f"actions_per_chunk={CHUNK}",
            "--policy-arg", "replan=3", "--tasks", TASK, "--episodes", "2",
            "--max-steps", "4", "--out", str(out), *extra]  # fmt: skip


def test_a_tiny_act_scored_through_lerobots_own_policy_server(tmp_path, server, act_dir):
    out = tmp_path / "run"
    assert main(args(server, out, act_dir)) == 0
    records = sorted(read_records(out), key=lambda r: r.episode)
    assert [r.episode for r in records] == [0, 1] and all(r.error is None for r in records)
    for r in records:
        assert r.steps == 4 and r.extra["server_calls"] == 2  # ceil(4 / 3)
        assert len(r.extra["latency_ms"]) == 2 and min(r.extra["latency_ms"]) > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["latency_ms"]["calls"] == 4
    info = json.loads((out / "run.json").read_text())["manifest"]["policy"]["info"]
    assert info == {"server": f"127.0.0.1:{server}", "protocol": "lerobot-async-grpc",
                    "policy_type": "act", "path": str(act_dir), "device": "cpu",
                    "actions_per_chunk": CHUNK}  # fmt: skip


def test_a_server_that_is_down_is_one_line_and_exit_2(tmp_path, act_dir, capsys):
    out = tmp_path / "run"
    assert main(args(free_port(), out, act_dir, "--policy-arg", "connect_timeout=2")) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "LeRobot policy server at 127.0.0.1:" in err
    assert "UNAVAILABLE" in err and not (out / "run.json").exists()


def test_a_checkpoint_the_server_cannot_load_is_one_line_and_exit_2(tmp_path, server, capsys):
    out = tmp_path / "run"
    assert main(args(server, out, tmp_path / "no_such_checkpoint")) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"LeRobot policy server at 127.0.0.1:{server}" in err
    assert not (out / "run.json").exists()


def test_the_answer_is_read_without_running_what_a_pickle_names():
    from occbench.policies.servers.lerobot_async import read_actions

    class Boom:
        def __reduce__(self):
            return (os.system, ("echo owned",))

    with pytest.raises(pickle.UnpicklingError, match="names posix.system"):
        read_actions(pickle.dumps([Boom()]))
    import torch
    from lerobot.async_inference.helpers import TimedAction

    chunk = torch.arange(14, dtype=torch.float32).reshape(2, 7)
    data = pickle.dumps([TimedAction(0.0, i, a) for i, a in enumerate(chunk)])
    assert np.array_equal(read_actions(data), chunk.numpy())
