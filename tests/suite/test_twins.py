"""Unoccluded twins: the companion suites, their derivation, the visibility bound."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from occbench import catalog
from occbench.bddl import parse_file, parse_string
from occbench.suite import twins

ROOT = Path(__file__).resolve().parents[2]
TWINNED = ("scene2_bowl", "scene4_drawer", "scene4_wine", "scene7_mug", "scene8_moka")


def _tool():
    spec = importlib.util.spec_from_file_location("make_twins", ROOT / "tools/make_twins.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_twins"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_twins_answer_when_named_but_are_not_listed():
    assert set(catalog.companion_suites()) == {"twin", "twin-lite"}
    assert not {"twin", "twin-lite"} & set(catalog.shipped_suites())
    assert not [t for t in catalog.task_files() if "twin" in t]
    assert sorted(catalog.task_files("twin-lite")) == [f"twin-lite/{s}" for s in TWINNED]
    assert catalog.provider_of("twin-lite/scene2_bowl") == "builtin"
    assert catalog.provider_of("twin/scene2_bowl") == "libero"
    assert catalog.canonical_id("twin/scene7_mug") == "twin/scene7_mug"


@pytest.mark.parametrize("stem", TWINNED)
def test_a_twin_keeps_its_tasks_budget_plan_and_init_state_count(stem):
    from occbench.policies.scripted import plan_key

    for look, of in (("twin-lite", stem), ("twin", f"occlusion/{stem}")):
        twin = f"{look}/{stem}"
        assert catalog.max_steps(twin) == catalog.max_steps(of)
        assert twins.twin_of(twin) == of
        assert plan_key(twin) == stem
        assert catalog.task_info(twin).init_states == 50
    assert twins.twin_of(stem) is None


@pytest.mark.parametrize("stem", TWINNED)
def test_a_twin_differs_from_its_task_only_in_the_moved_regions(stem):
    task = parse_file(ROOT / "tasks/occlusion" / f"{stem}.bddl")
    twin = parse_file(ROOT / "tasks/twins" / f"{stem}.bddl")
    moved = {m.region: m.ranges for m in _tool().MOVES[stem]}
    assert (twin.language, twin.goal, twin.init) == (task.language, task.goal, task.init)
    assert twin.critical_cue == task.critical_cue
    assert twin.objects == task.objects and twin.fixtures == task.fixtures
    for a, b in zip(task.regions, twin.regions, strict=True):
        if a.name in moved:
            assert b.ranges == (moved[a.name],) and b.yaw_rotation == a.yaw_rotation
        else:
            assert b == a
    assert "Twin (tools/make_twins.py" in twin.sheet


def test_the_shipped_twins_are_what_the_tool_derives_today():
    # a layout change on main makes them stale: run tools/make_twins.py, remake init states
    assert _tool().main(["--check"]) == 0


def test_a_region_the_task_lacks_is_refused():
    tool = _tool()
    text = (ROOT / "tasks/occlusion/scene2_bowl.bddl").read_text()
    with pytest.raises(tool.TwinError, match="no single region 'shelf_region'"):
        tool.twin_text("scene2_bowl", text, (tool.Move("shelf_region", (0, 0, 0, 0), "x"),))


def test_twin_text_moves_one_region_and_nothing_else():
    tool = _tool()
    text = (ROOT / "tasks/occlusion/scene2_bowl.bddl").read_text()
    out = tool.twin_text("scene2_bowl", text, (tool.Move("cabinet_region", (1, 2, 3, 4), "w"),))
    regions = {r.name: r for r in parse_string(out).regions}
    assert regions["cabinet_region"].ranges == ((1.0, 2.0, 3.0, 4.0),)
    assert regions["left_plate_region"].ranges == ((-0.38, -0.50, -0.10, -0.32),)
    before, after = text.splitlines(), out.splitlines()
    note = len(after) - len(before)  # the twin's lines, after the sheet's first
    assert all(line.startswith(";") for line in after[1 : 1 + note])
    kept = [after[0], *after[1 + note :]]
    changed = [a for a, b in zip(before, kept, strict=True) if a != b]
    assert len(changed) == 1 and "cabinet_region" in changed[0]


@pytest.mark.parametrize(
    ("means", "passed"),
    [([0.7], True), ([0.69], False), ([], False), ([1.0, 0.4], True), ([0.9, 0.3], False)],
)
def test_visible_bound_is_on_the_mean_of_the_episodes(means, passed):
    check = twins.VisibleCheck("t", "cue", "s" * 64, 128, 4, means)
    assert check.passed is passed


def test_writing_a_looks_meta_back_keeps_the_shared_keys_shared(tmp_path):
    import json

    doc = {"listed": False, "no_twin": {"x": "why"}, "suite": tmp_path.name,
           "looks": {"a": {"about": "A", "tasks": {"t": {"max_steps": 5}}}}}  # fmt: skip
    (tmp_path / "suite.json").write_text(json.dumps(doc))
    (tmp_path / "t.bddl").write_text("")
    suite = catalog.FolderSuite(tmp_path, "a", "a")
    meta = suite.meta()
    meta["tasks"]["t"]["visible"] = {"ok": True}
    suite.write_meta(meta)
    back = json.loads((tmp_path / "suite.json").read_text())
    assert back["looks"]["a"] == {
        "about": "A",
        "tasks": {"t": {"max_steps": 5, "visible": {"ok": True}}},
    }
    assert back["no_twin"] == {"x": "why"} and back["listed"] is False


def test_certify_visible_refuses_zero_states_in_one_line(capsys):
    from occbench.cli import main

    assert main(["certify", "twin-lite/scene8_moka", "--visible", "--states", "0"]) == 2
    assert "--states must be at least 1, got 0" in capsys.readouterr().err
