"""``occbench collect``: a thin shell; errors are one line and exit code 2."""

import datasets  # noqa: F401  (imported first: the CLI's no-progress-bar setting stays its own)
import pytest

from occbench.cli import EXIT_BAD_INPUT, main
from occbench.dataset import sidecar
from occbench.dataset.format import open_lerobot


@pytest.fixture(autouse=True)
def _own_environment(monkeypatch):
    monkeypatch.setenv("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")


def one_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    return lines[0]


def test_collect_then_refuse_another_task(tmp_path, capsys):
    out = tmp_path / "ds"
    argv = [
        "collect",
        "--task",
        "scene2_bowl",
        "--device",
        "scripted",
        "--episodes",
        "1",
        "--out",
        str(out),
        "--view",
        "none",
        "--mcap",
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "kept 1 of 1 episodes tried" in printed and f"{out} now has 1" in printed
    assert "raw log: " in printed and len(list((out / "raw").glob("session-*.mcap"))) == 1
    assert open_lerobot(out).num_episodes == 1
    assert sidecar.read_episodes(out)[0]["success"] is True

    again = [
        "collect",
        "--task",
        "scene1_bowl",
        "--device",
        "scripted",
        "--out",
        str(out),
        "--resume",
        "--view",
        "none",
    ]
    assert main(again) == EXIT_BAD_INPUT
    err = one_line(capsys.readouterr().err)
    assert err.startswith(f"dataset {out} was recorded for task scene2_bowl / model ")
    assert ", not scene1_bowl / model " in err

    assert main(argv) == EXIT_BAD_INPUT
    assert "already exists; pass --resume" in one_line(capsys.readouterr().err)


def test_bad_input_is_one_line(tmp_path, capsys):
    base = ["collect", "--task", "scene2_bowl", "--out", str(tmp_path / "x"), "--view", "none"]
    assert main([*base, "--device", "joystick"]) == EXIT_BAD_INPUT
    assert "unknown device 'joystick'" in one_line(capsys.readouterr().err)
    assert main([*base, "--device", "web", "--device-arg", "port"]) == EXIT_BAD_INPUT
    assert "KEY=VALUE" in one_line(capsys.readouterr().err)
    assert main([*base, "--device", "web", "--device-arg", "colour=red"]) == EXIT_BAD_INPUT
    assert "unknown device option 'colour'" in one_line(capsys.readouterr().err)
    bad_task = [
        "collect",
        "--task",
        "no_such_task",
        "--device",
        "scripted",
        "--out",
        str(tmp_path / "y"),
    ]
    assert main(bad_task) == EXIT_BAD_INPUT
    assert "unknown task 'no_such_task'" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
