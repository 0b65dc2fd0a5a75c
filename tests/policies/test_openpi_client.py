"""The openpi client against a real server process written to openpi's websocket protocol."""

import json
import math
import socket
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("msgpack")

from occbench import catalog  # noqa: E402
from occbench.cli import main  # noqa: E402
from occbench.eval.runner import read_records  # noqa: E402
from occbench.policies import registry  # noqa: E402

TASK = "scene2_bowl"
SERVER = Path(__file__).with_name("openpi_server.py")
REPO = Path(__file__).resolve().parents[2]
METADATA = {"policy": "test-pi0", "action_horizon": 10, "nested": {"cams": ["a", "b"]}}
OPENPI = "openpi" if "openpi" in registry.entry_points() else (
    "occbench.policies.servers.openpi:OpenpiPolicy")  # fmt: skip


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(port, log, *extra):
    proc = subprocess.Popen(
        [sys.executable, str(SERVER), "--port", str(port), "--log", str(log),
         "--metadata", json.dumps(METADATA), *extra],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout.readline().strip() == "ready"
    return proc


@pytest.fixture()
def server(tmp_path):
    procs = []

    def start(*extra, port=None):
        port = port or free_port()
        procs.append(start_server(port, tmp_path / "calls.jsonl", *extra))
        return port

    yield start
    for proc in procs:
        proc.kill()
        proc.wait()


def calls(tmp_path):
    path = tmp_path / "calls.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def sent_chunk(call, horizon=10):
    rows = np.zeros((horizon, 7))
    rows[:, 0], rows[:, 1], rows[:, 6] = call / 1000, np.arange(horizon) / 100, -1.0
    return rows


def score_args(port, out, *extra):
    return ["score", "--policy", OPENPI, "--policy-arg", "host=127.0.0.1",
            "--policy-arg", f"port={port}", "--policy-arg", "replan=3", "--tasks", TASK,
            "--episodes", "2", "--max-steps", "4", "--out", str(out), *extra]  # fmt: skip


def test_the_plug_in_is_registered_as_openpi():
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())
    eps = meta["project"]["entry-points"]["occbench.policies"]
    assert eps["openpi"] == "occbench.policies.servers.openpi:OpenpiPolicy"
    assert registry.find("occbench.policies.servers.openpi:OpenpiPolicy").__name__ == "OpenpiPolicy"
    assert any(d.startswith("msgpack") for d in meta["project"]["dependencies"])


def test_two_episodes_scored_through_the_server(tmp_path, server, capsys):
    port = server()
    out = tmp_path / "run"
    assert main(score_args(port, out)) == 0
    records = sorted(read_records(out), key=lambda r: r.episode)
    assert [r.episode for r in records] == [0, 1] and all(r.error is None for r in records)
    for r in records:
        assert r.steps == 4 and r.extra["server_calls"] == math.ceil(4 / 3)
        assert len(r.extra["latency_ms"]) == 2 and all(x > 0 for x in r.extra["latency_ms"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["latency_ms"]["calls"] == 4 and summary["latency_ms"]["max"] > 0
    policy = json.loads((out / "run.json").read_text())["manifest"]["policy"]
    assert policy["info"]["metadata"] == METADATA and policy["isolation"] == "process"
    assert policy["info"]["server"] == f"ws://127.0.0.1:{port}"
    language = catalog.load(TASK).language
    episode_calls = [c for c in calls(tmp_path) if c["prompt"] == language]
    probes = [c for c in calls(tmp_path) if c["prompt"] == ""]
    assert len(episode_calls) == 4 and len(probes) == 2  # a probe by the check, one by the worker
    first = episode_calls[0]
    for key in ("observation/image", "observation/wrist_image"):
        assert first[key]["shape"] == [224, 224, 3] and first[key]["dtype"] == "|u1"
    state = first["observation/state"]
    assert state["shape"] == [8] and state["dtype"] == "<f8"


def test_the_actions_executed_are_the_chunks_the_server_sent(tmp_path, server):
    from occbench.eval.episode import EpisodeSpec
    from occbench.eval.runner import EpisodeWorker, RunSettings

    port = server()
    settings = RunSettings(OPENPI, {"host": "127.0.0.1", "port": str(port), "replan": "3"},
                           tasks=(TASK,), episodes=1, max_steps={TASK: 7},
                           isolation="process")  # fmt: skip
    worker = EpisodeWorker(settings)
    try:
        env = worker._env_for(TASK)
        executed = []
        real_step = env.step

        def step(action):
            executed.append(np.array(action))
            return real_step(action)

        env.step = step
        record = worker.run(EpisodeSpec(TASK, 0, 0, 0, 7))
    finally:
        worker.stop()
    assert record.error is None and record.steps == 7 and record.extra["server_calls"] == 3
    language = catalog.load(TASK).language
    ks = [c["call"] for c in calls(tmp_path) if c["prompt"] == language]
    assert len(ks) == math.ceil(7 / 3)
    expected = np.concatenate([sent_chunk(k)[:3] for k in ks])[:7]
    from occbench.protocol import WARMUP_STEPS

    assert len(executed) == WARMUP_STEPS + 7
    assert np.allclose(np.stack(executed[WARMUP_STEPS:]), expected)


def test_a_server_that_is_down_is_one_line_and_exit_2_before_any_episode(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(score_args(free_port(), out)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "openpi server at ws://127.0.0.1:" in err
    assert "is not reachable" in err
    assert not (out / "run.json").exists()


def test_a_server_that_answers_wrongly_is_one_line_and_exit_2(tmp_path, server, capsys):
    port = server("--handshake", "text")
    out = tmp_path / "run"
    assert main(score_args(port, out)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not its metadata" in err
    assert not (out / "run.json").exists()


def test_a_connection_lost_mid_run_costs_its_episode_and_resume_finishes(tmp_path, server, capsys):
    # calls 1 and 2 are the two probes, 3 is episode 0's first: the server dies on its second
    port = server("--exit-on-call", "4")
    out = tmp_path / "run"
    assert main(score_args(port, out)) == 2
    err = capsys.readouterr().err.strip()  # the progress bar, then one line
    assert "Traceback" not in err
    last = err.splitlines()[-1]
    assert f"the run stopped before {TASK} episode 1" in last and "--resume" in last
    (lost,) = read_records(out)
    assert lost.episode == 0 and lost.success is False and lost.steps == 3
    assert "connection to openpi server" in lost.error and "lost" in lost.error
    server(port=port)  # the server is back
    assert main(score_args(port, out, "--resume")) == 0
    records = sorted(read_records(out), key=lambda r: r.episode)
    assert [r.episode for r in records] == [0, 1]
    assert records[0].error == lost.error and records[1].error is None
    assert records[1].extra["server_calls"] == 2
