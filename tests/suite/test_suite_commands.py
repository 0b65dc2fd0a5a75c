"""The suite's commands through the CLI (issue 18.4): init-states --calibrate, certify --png/--json,
and every stored init state regenerated bit for bit (slow)."""

import json
import math
import shutil

import cv2
import numpy as np
import pytest

from occbench import catalog, init_states
from occbench.cli import main
from occbench.suite import calibrate

TASK = "scene2_bowl"
TASKS = sorted(catalog.task_files("occlusion-lite"))


@pytest.fixture()
def scratch_tasks(tmp_path, monkeypatch):
    """A copy of the shipped task folder that the commands write into instead of the tree."""
    real = catalog.task_root() / "occlusion"
    files = [real / "suite.json", real / "init_states" / f"{TASK}.npz"]
    before = [f.read_bytes() for f in files]
    root = tmp_path / "tasks"
    shutil.copytree(real, root / "occlusion")
    monkeypatch.setattr(catalog, "task_root", lambda: root)
    catalog.suite.cache_clear()  # suites are cached by name
    yield root / "occlusion"
    catalog.suite.cache_clear()
    assert [f.read_bytes() for f in files] == before  # the real tree was not touched


@pytest.mark.slow  # the expert from 2 init states: ~40 s
def test_init_states_calibrate_writes_states_and_max_steps(scratch_tasks, capsys):
    before = json.loads((scratch_tasks / "suite.json").read_text())["looks"]["occlusion-lite"]
    stored = init_states.load(scratch_tasks / "init_states" / f"{TASK}.npz")
    shipped = catalog.init_state_file(TASK)  # (the copy, since task_root is patched)
    assert shipped.parent.parent == scratch_tasks
    argv = ["init-states", "--tasks", TASK, "--count", "2", "--calibrate"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    made = init_states.load(scratch_tasks / "init_states" / f"{TASK}.npz")
    # the first two states, bit for bit, for today's model
    np.testing.assert_array_equal(made.states, stored.states[:2])
    np.testing.assert_array_equal(made.seeds, [0, 1])
    assert made.model_hash == stored.model_hash
    # max steps: 1.5 x the expert's longest success over those 2 states, rounded up to ten
    doc = json.loads((scratch_tasks / "suite.json").read_text())
    after = doc["looks"]["occlusion-lite"]  # the bare id's look: only its section changed
    assert doc["looks"]["occlusion"] == json.loads(
        (catalog.task_root() / "occlusion" / "suite.json").read_text()
    )["looks"]["occlusion"]
    entry = after["tasks"][TASK]
    assert entry["expert"]["episodes"] == 2 and entry["expert"]["successes"] == 2
    longest = entry["expert"]["longest"]
    assert 50 < longest < 400
    assert entry["max_steps"] == math.ceil(1.5 * longest / 10) * 10
    assert f"{TASK}: expert 2/2, longest {longest} steps -> max_steps {entry['max_steps']}" in out
    # the other tasks' entries are left as they were
    assert {t: after["tasks"][t] for t in before["tasks"] if t != TASK} == {
        t: v for t, v in before["tasks"].items() if t != TASK
    }


def test_the_longest_success_decides_max_steps():
    run = calibrate.ExpertRun(TASK, 3, 4, 121, (100, 121, -1, 80))
    assert run.max_steps == 190  # 181.5 -> 190
    assert calibrate.ExpertRun(TASK, 1, 1, 120, (120,)).max_steps == 180  # exactly 180
    assert calibrate.success_rate(run) == 0.75


@pytest.mark.slow  # the expert's episode measured from 7 cameras: ~40 s
def test_certify_json_and_png(tmp_path, capsys):
    png = tmp_path / "png"
    argv = ["certify", TASK, "--states", "1", "--every", "20", "--json", "--png", str(png)]
    code = main(argv)
    report = json.loads(capsys.readouterr().out)
    cert = report["tasks"][TASK]
    assert code == 0 and cert["passed"] is True
    assert cert["critical_object"] == "plate_1"
    cams = cert["cameras"]
    assert {
        "agentview",
        "wrist",
        "ring_060",
        "ring_120",
        "ring_240",
        "ring_300",
        "overhead",
    } <= set(cams)
    for objs in cams.values():
        for stat in objs.values():
            assert 0.0 <= stat["min"] <= stat["mean"] <= 1.0
    assert cams["agentview"]["plate_1"]["mean"] <= 0.35  # hidden, as the verdict says
    sheet = cv2.imread(str(png / f"{TASK}.png"))
    assert sheet is not None and sheet.shape[0] > 150 and sheet.shape[1] > 7 * 150
    magenta = (sheet[..., 0] > 200) & (sheet[..., 1] < 60) & (sheet[..., 2] > 200)
    assert magenta.sum() > 50  # the critical object's outline is drawn
    # without --json: the table, the verdict and where the sheets went
    assert main(["certify", TASK, "--states", "1", "--every", "20", "--png", str(png)]) == 0
    text = capsys.readouterr().out
    assert "plate_1" in text and f"{png}/" in text


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_all_50_init_states_regenerate_bit_for_bit(task):
    path = catalog.resolve(task)
    stored = init_states.load(init_states.path_for(path))
    fresh = calibrate.generate(path, count=len(stored), progress=False)
    assert len(stored) == 50
    np.testing.assert_array_equal(fresh.states, stored.states)
    np.testing.assert_array_equal(fresh.seeds, stored.seeds)
    assert fresh.model_hash == stored.model_hash
