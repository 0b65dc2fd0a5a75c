"""occbench.eval.gap: paired arms, exact McNemar, Wilson intervals, the gap table's files."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from occbench.eval import gap
from occbench.eval.gap import GapError

ROOT = Path(__file__).resolve().parents[2]


def _run(folder: Path, task: str, outcomes: list[bool], init_sha: str = "i" * 64) -> Path:
    """A finished score run of one task: episode i from init state i."""
    folder.mkdir(parents=True)
    lines = [
        json.dumps({"task": task, "episode": i, "init_index": i, "success": s, "steps": 5})
        for i, s in enumerate(outcomes)
    ]
    (folder / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    manifest = {"task_sha256": {task: "t" * 64}, "init_state_sha256": {task: init_sha}}
    (folder / "run.json").write_text(json.dumps({"settings": {}, "manifest": manifest}))
    (folder / "summary.json").write_text("{}")
    return folder


@pytest.mark.parametrize(
    ("b", "c", "p"),
    [
        (5, 0, 0.0625),  # 2 * (1/2)^5
        (0, 5, 0.0625),
        (6, 1, 0.125),  # 2 * (1 + 7) / 2^7
        (10, 2, 158 / 4096),  # 2 * (1 + 12 + 66) / 2^12
        (3, 3, 1.0),  # 2 * 42/64 > 1
        (0, 0, 1.0),
        (1, 0, 1.0),  # 2 * 1/2
    ],
)
def test_mcnemar_exact_values(b, c, p):
    assert gap.mcnemar_exact(b, c) == pytest.approx(p, abs=1e-12)


def test_mcnemar_refuses_negative_counts():
    with pytest.raises(ValueError, match="b=-1"):
        gap.mcnemar_exact(-1, 2)


def test_compare_counts_discordant_pairs_by_init_index(tmp_path):
    # Twin wins on 0-4 where Two fails; both win on 5; both fail on 6-9; Two never wins alone
    two = gap.read_arm(_run(tmp_path / "two", "scene2_bowl", [False] * 5 + [True] + [False] * 4))
    twin = gap.read_arm(_run(tmp_path / "twin", "twin-lite/scene2_bowl", [True] * 6 + [False] * 4))
    out = gap.compare(twin, two)
    assert (out["b"], out["c"], out["pairs"]) == (5, 0, 10)
    assert out["difference"] == pytest.approx(0.5)
    assert out["p_value"] == pytest.approx(0.0625)


def test_pairing_is_by_init_index_not_by_line_order(tmp_path):
    folder = tmp_path / "shuffled"
    folder.mkdir()
    rows = [(3, True), (0, False), (2, False), (1, True)]
    (folder / "episodes.jsonl").write_text(
        "".join(json.dumps({"task": "t", "init_index": i, "success": s}) + "\n" for i, s in rows)
    )
    arm = gap.read_arm(folder)
    assert arm.outcomes == {0: False, 1: True, 2: False, 3: True}
    base = gap.read_arm(_run(tmp_path / "base", "t", [False, False, False, True]))
    assert (gap.compare(arm, base)["b"], gap.compare(arm, base)["c"]) == (1, 0)


def test_wilson_interval_of_an_arm(tmp_path):
    arm = gap.read_arm(_run(tmp_path / "r", "t", [True] * 7 + [False] * 3))
    rate = arm.rate()
    assert (rate["successes"], rate["episodes"], rate["rate"]) == (7, 10, 0.7)
    assert rate["ci95"] == pytest.approx([0.3968, 0.8922], abs=1e-4)  # Wilson's table value


def test_other_init_indices_are_refused(tmp_path):
    a = gap.read_arm(_run(tmp_path / "a", "t", [True] * 4))
    b = gap.read_arm(_run(tmp_path / "b", "t", [True] * 5))
    with pytest.raises(GapError, match=r"not the same init indices \(differ at \[4\]\)"):
        gap.compare(a, b)


def test_an_index_scored_twice_is_refused_with_its_line(tmp_path):
    folder = tmp_path / "dup"
    folder.mkdir()
    rec = json.dumps({"task": "t", "init_index": 0, "success": True})
    (folder / "episodes.jsonl").write_text(f"{rec}\n{rec}\n")
    with pytest.raises(GapError, match=r"episodes.jsonl:2: init index 0 scored twice"):
        gap.read_arm(folder)


def test_two_and_three_on_other_init_states_are_refused(tmp_path):
    arms = {
        "two": gap.read_arm(_run(tmp_path / "two", "t", [True, False], init_sha="a" * 64)),
        "three": gap.read_arm(_run(tmp_path / "three", "t", [True, True], init_sha="b" * 64)),
    }
    with pytest.raises(GapError, match="other init_state_sha256"):
        gap.task_gap(arms)


def _layout(root: Path) -> None:
    stem = "scene2_bowl"
    _run(gap.run_dir(root, "occlusion-lite", stem, "two"), stem, [False] * 8 + [True, True])
    _run(gap.run_dir(root, "occlusion-lite", stem, "three"), stem, [True] * 6 + [False] * 4)
    _run(gap.run_dir(root, "occlusion-lite", stem, "twin"), f"twin-lite/{stem}", [True] * 10)


def test_gap_table_rows_and_markdown(tmp_path):
    _layout(tmp_path)
    runs = gap.find_runs(tmp_path)
    assert list(runs) == [("occlusion-lite", "scene2_bowl")]
    doc = gap.gap_table(runs)
    (row,) = doc["rows"]
    assert [row["arms"][a]["successes"] for a in gap.ARMS] == [2, 6, 10]
    # three vs two: three wins alone on 0-5 (6), two wins alone on 8-9 (2): p = 2*(1+8+28)/256
    rec = row["third_view_recovery"]
    assert (rec["b"], rec["c"], rec["difference"]) == (6, 2, pytest.approx(0.4))
    assert rec["p_value"] == pytest.approx(74 / 256)
    occ = row["occlusion_gap"]
    assert (occ["b"], occ["c"]) == (8, 0)
    assert occ["p_value"] == pytest.approx(2 / 256)
    md = gap.to_markdown(doc).splitlines()
    assert md[2].startswith("| occlusion-lite | scene2_bowl | 20% [")
    assert "+80 pts (b=8, c=0, p=0.00781)" in md[2]
    assert "+40 pts (b=6, c=2, p=0.289)" in md[2]


def test_unfinished_runs_are_not_found(tmp_path):
    _layout(tmp_path)
    (gap.run_dir(tmp_path, "occlusion-lite", "scene2_bowl", "twin") / "summary.json").unlink()
    assert set(gap.find_runs(tmp_path)[("occlusion-lite", "scene2_bowl")]) == {"two", "three"}


def _tool():
    spec = importlib.util.spec_from_file_location("gap_table", ROOT / "tools/gap_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_tool_writes_markdown_and_json(tmp_path):
    _layout(tmp_path / "runs")
    assert _tool().main([str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 0
    doc = json.loads((tmp_path / "out" / "gap.json").read_text())
    assert doc["rows"][0]["occlusion_gap"]["p_value"] == pytest.approx(2 / 256)
    assert "| occlusion-lite | scene2_bowl |" in (tmp_path / "out" / "gap.md").read_text()


def test_tool_refuses_an_empty_root(tmp_path, capsys):
    assert _tool().main([str(tmp_path)]) == 2
    assert "no finished runs" in capsys.readouterr().err
