"""Best fixed views per task and per look (issue 14.4): recorded into the look's own section."""

import json

import pytest

from occbench import best_view as bv
from occbench import catalog
from occbench.suite import views


def _doc(task, camera, mean):
    cert = {"best_view": {"camera": camera, "episode_mean": mean}, "size": 128,
            "expert": {"episodes": 50, "successes": 50, "every": 4}}  # fmt: skip
    return {"tasks": {task: cert}}


def test_each_look_records_and_reads_its_own_best_view(scratch_suite):
    before = json.loads((scratch_suite / "suite.json").read_text())
    views.record_json(_doc("occlusion/scene2_bowl", "ring_240", 0.912345))
    views.record_json(_doc("occlusion-lite/scene7_mug", "ring_120", 0.5))
    after = json.loads((scratch_suite / "suite.json").read_text())
    full = after["looks"]["occlusion"]["tasks"]["scene2_bowl"]["best_view"]
    assert full == {"camera": "ring_240", "episode_mean": 0.9123, "episodes": 50, "every": 4,
                    "size": 128, "rule": views.RULE}  # fmt: skip
    assert bv.best_view("occlusion/scene2_bowl") == "ring_240"
    lite_before = before["looks"]["occlusion-lite"]["tasks"]
    assert bv.best_view("scene2_bowl") == lite_before["scene2_bowl"]["best_view"]["camera"]
    assert bv.best_view("scene7_mug") == "ring_120"  # occlusion-lite/<stem> is <stem>
    lite = after["looks"]["occlusion-lite"]["tasks"]
    assert {t: v for t, v in lite.items() if t != "scene7_mug"} == {
        t: v for t, v in before["looks"]["occlusion-lite"]["tasks"].items() if t != "scene7_mug"
    }
    recorded = {
        f"occlusion/{t}": v["best_view"]["camera"]
        for t, v in before["looks"]["occlusion"]["tasks"].items()
        if "best_view" in v
    }
    assert bv.best_views("occlusion") == {**recorded, "occlusion/scene2_bowl": "ring_240"}
    assert "ring_240" in bv.every_best_view()


def test_a_look_without_a_best_view_names_the_command(scratch_suite):
    meta = json.loads((scratch_suite / "suite.json").read_text())
    meta["looks"]["occlusion"]["tasks"].get("scene4_wine", {}).pop("best_view", None)
    (scratch_suite / "suite.json").write_text(json.dumps(meta))
    catalog.suite.cache_clear()
    with pytest.raises(bv.BestViewError, match="certify occlusion/scene4_wine --record"):
        bv.best_view("occlusion/scene4_wine")
