"""bench/table4.sh and bench/table4.py: what each step is told, and table4.md's columns.

The script runs against a fake ``occbench`` (``OCC=``) that records its arguments and
writes just what the next step looks for, so the test sees every command the script would
run without collecting, training or scoring anything.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

FAKE = """#!{python}
import json, os, sys
from pathlib import Path
args = sys.argv[1:]
with open(os.environ["FAKE_LOG"], "a") as log:
    log.write(json.dumps(args) + "\\n")
def opt(name):
    return args[args.index(name) + 1]
cmd = args[0]
if cmd == "collect":
    Path(opt("--out")).mkdir(parents=True)
elif cmd == "replay":
    (Path(opt("--out")) / "meta").mkdir(parents=True)
    (Path(opt("--out")) / "meta" / "info.json").write_text("{{}}")
elif cmd == "train":
    out = Path(opt("--out"))
    out.mkdir(parents=True, exist_ok=True)
    stage = opt("--stage")
    (out / ("vq.safetensors" if stage == "tokenizer" else "training.json")).write_text(
        json.dumps({{"stages": {{stage: {{}}}}}}))
elif cmd == "score":
    Path(opt("--out")).mkdir(parents=True)
    (Path(opt("--out")) / "summary.json").write_text(json.dumps(opt("--tasks").split(",")))
elif args[:2] == ["leaderboard", "add"]:
    tasks = json.loads((Path(args[2]) / "summary.json").read_text())
    name, subs = opt("--name"), Path(opt("--root")) / "submissions"
    subs.mkdir(parents=True, exist_ok=True)
    # each task's rate names it: scene<N>_... -> N / 10
    rates = {{t: {{"success_rate": int(t[5]) / 10}} for t in tasks}}
    row = {{"name": name, "tasks": rates, "average": 0.5}}
    (subs / (name.replace(" ", "_") + ".json")).write_text(json.dumps(row))
"""


def _module():
    spec = importlib.util.spec_from_file_location("table4", ROOT / "bench/table4.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[Path, list[list[str]]]:
    """bench/table4.sh with its defaults on the six tasks, against the fake occbench."""
    root = tmp_path_factory.mktemp("table4")
    fake = root / "occbench"
    fake.write_text(FAKE.format(python=sys.executable))
    fake.chmod(0o755)
    env = {**os.environ, "OCC": str(fake), "PY": sys.executable, "FAKE_LOG": str(root / "log")}
    out = root / "out"
    done = subprocess.run(["bash", str(ROOT / "bench/table4.sh"), "--out", str(out)], env=env,
                          cwd=ROOT, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 0, done.stderr
    calls = [json.loads(line) for line in (root / "log").read_text().splitlines()]
    return out, calls


def _flag(call: list[str], name: str) -> str | None:
    return call[call.index(name) + 1] if name in call else None


def test_three_camera_is_trained_with_the_side_view_it_is_scored_with(run):
    from occbench.best_view import best_views

    _, calls = run
    manual = bool(best_views())  # today's suite.json records the six best views
    trains = {(_flag(c, "--policy"), _flag(c, "--stage")): c for c in calls if c[0] == "train"}
    want = "manual" if manual else "ring_120"
    assert _flag(trains["three_camera", "world"], "--side-view") == want
    assert _flag(trains["three_camera", "action"], "--side-view") == want
    for key in (("two_camera", "world"), ("univiewvla", "action"), ("univiewvla", "tokenizer")):
        assert "--side-view" not in trains[key], key
    (three,) = [c for c in calls if c[0] == "score" and "checkpoint=" in " ".join(c)
                and c[c.index("--policy") + 1] == "three_camera"]  # fmt: skip
    args = [three[i + 1] for i, a in enumerate(three) if a == "--policy-arg"]
    assert ("side_view=manual" in args) == manual
    assert not any(a.startswith("side_view=") and a != "side_view=manual" for a in args)


def test_training_frames_are_rendered_by_default(run):
    _, calls = run
    trains = [c for c in calls if c[0] == "train"]
    assert len(trains) == 7  # the tokenizer, then world and action for each of three
    assert {_flag(c, "--frames") for c in trains} == {"render"}


def test_a_bad_frames_value_is_one_line_before_any_work(tmp_path):
    argv = ["bash", str(ROOT / "bench/table4.sh"), "--out", str(tmp_path / "o"), "--frames", "mp4"]
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr == "table4.sh: --frames is video or render\n"
    assert not (tmp_path / "o").exists()


def test_table4_md_puts_each_paper_number_under_its_task(run):
    out, _ = run
    lines = (out / "table4.md").read_text().splitlines()
    head = [c.strip() for c in lines[4].strip("|").split("|")]
    assert head == [
        "Method",
        "scene1_bowl",
        "scene2_bowl",
        "scene4_wine",
        "scene4_drawer",
        "scene7_mug",
        "scene8_moka",
        "Avg.",
    ]  # the paper's Tasks 1-6, in order
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines[6:]]
    by_name = {rows[i][0]: (rows[i], rows[i + 1]) for i in range(0, len(rows), 2)}
    ours, paper = by_name["Two-Camera Policy"]
    cells = dict(zip(head, paper, strict=True))
    # the paper's Two-Camera row: Task 3 (wine) 34, Task 4 (drawer) 26, Task 6 (moka) 4
    assert cells["scene4_wine"] == "*34*" and cells["scene4_drawer"] == "*26*"
    assert cells["scene1_bowl"] == "*24*" and cells["scene8_moka"] == "*4*"
    assert cells["Avg."] == "*40.0*"
    # this run's cells sit under the same names (the fake rates name their scene)
    assert dict(zip(head, ours, strict=True))["scene4_wine"] == "40.0"
    _, paper3 = by_name["Three-Camera Policy"]
    three = dict(zip(head, paper3, strict=True))
    assert (three["scene4_wine"], three["scene4_drawer"], three["scene7_mug"]) == (
        "*68*",
        "*88*",
        "*100*",
    )


def test_a_task_subset_keeps_the_paper_numbers_by_name():
    table4 = _module()
    tasks = ["scene8_moka", "occlusion/scene4_wine"]
    rows = {name: {"tasks": {t: {"success_rate": 0.0} for t in tasks}, "average": 0.0}
            for name in table4.PAPER_TABLE4}  # fmt: skip
    text = table4.markdown(rows, tasks)
    lines = text.splitlines()
    assert lines[4] == "| Method | occlusion/scene4_wine | scene8_moka | Avg. |"
    assert lines[7] == "| *paper* | *34* | *4* | - |"  # no paper average for two tasks
    assert table4.paper_cell("UniviewVLA (Entropy)", "scene4_drawer") == 88
    assert table4.paper_cell("UniviewVLA (Entropy)", "scene9_new") is None


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ({}, "table4.py: {board} has no row 'Two-Camera Policy' (rows: none); "
             "run bench/table4.sh to the end"),
        ({"Two-Camera Policy": ["scene1_bowl", "scene8_moka"]},
         "table4.py: {board} has no row 'Three-Camera Policy' (rows: Two-Camera Policy); "
         "run bench/table4.sh to the end"),
        ({name: ["scene1_bowl"] for name in ("Two-Camera Policy", "Three-Camera Policy",
                                            "UniviewVLA (Manual)", "UniviewVLA (Entropy)")},
         "table4.py: {board}'s row 'Two-Camera Policy' has no scene8_moka"),
    ],
)  # fmt: skip
def test_a_board_without_every_row_and_task_is_one_line_and_no_table(tmp_path, capsys, rows,
                                                                      message):  # fmt: skip
    table4 = _module()
    subs = tmp_path / "board" / "submissions"
    subs.mkdir(parents=True)
    for i, (name, tasks) in enumerate(rows.items()):
        row = {"name": name, "tasks": {t: {"success_rate": 0.5} for t in tasks}, "average": 0.5}
        (subs / f"{i}.json").write_text(json.dumps(row))
    assert table4.main([str(tmp_path), "scene1_bowl", "scene8_moka"]) == 2
    assert capsys.readouterr().err == message.format(board=tmp_path / "board") + "\n"
    assert not (tmp_path / "table4.md").exists()
