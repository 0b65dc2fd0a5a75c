"""tools/certificate_md.py: the criticality table reads each task's rates and verdict."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _tool():
    spec = importlib.util.spec_from_file_location(
        "certificate_md", ROOT / "tools/certificate_md.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _crit(expert, cue, replay, n=50):
    ok = {
        "expert": expert / n >= 0.9,
        "cue_blind": cue / n <= 0.25,
        "replay_blind": replay / n <= 0.2,
    }
    return {
        "cue": "plate_1", "cue_spread_cm": 27.71, "cue_spread_deg": 0.0, "states": n,
        "successes": {"expert": expert, "cue_blind": cue, "replay_blind": replay},
        "checks": {k: {"ok": v} for k, v in ok.items()}, "passed": all(ok.values()),
    }  # fmt: skip


def test_criticality_rows_give_counts_and_name_the_failed_bounds():
    tool = _tool()
    tasks = {
        "scene2_bowl": {
            "checks": {
                "agent_view_episode_mean": {"value": 0.004},
                "wrist_approach_mean": {"value": 0.0},
            },
            "best_view": {"camera": "ring_120", "episode_mean": 0.953},
            "criticality": _crit(50, 3, 0),
        },  # fmt: skip
        "scene4_wine": {"criticality": _crit(47, 13, 11)},  # --criticality-only: no visibility
        "scene7_mug": {"checks": {}},  # no criticality object: no row
    }
    rows = tool.criticality_table(tasks)[2:]
    assert rows == [
        "| scene2_bowl | plate_1 | 27.7 | 0.0 | 50/50 | 3/50 | 0/50 | 0.00 | 0.00 "
        "| ring_120 (0.95) | critical |",
        "| scene4_wine | plate_1 | 27.7 | 0.0 | 47/50 | 13/50 | 11/50 | - | - | - "
        "| NOT critical: cue_blind, replay_blind |",  # 13/50 > 0.25, 11/50 > 0.20
    ]


def test_a_criticality_only_document_prints_no_occlusion_table():
    tool = _tool()
    assert tool.tasks_table({"scene4_wine": {"criticality": _crit(47, 4, 2)}}) == []
