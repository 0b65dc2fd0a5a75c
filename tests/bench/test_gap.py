"""bench/gap.py: each arm's task and cameras, resuming only the same recipe, the recipe table."""

from __future__ import annotations

import importlib.util
import json
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from occbench.eval.gap import run_dir

ROOT = Path(__file__).resolve().parents[2]


def _module():
    spec = importlib.util.spec_from_file_location("gap_bench", ROOT / "bench/gap.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["gap_bench"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _best(look: str, stem: str) -> str:
    doc = json.loads((ROOT / "tasks/occlusion/suite.json").read_text())
    return doc["looks"][look]["tasks"][stem]["best_view"]["camera"]


@pytest.mark.parametrize(
    ("look", "arm", "task"),
    [
        ("lite", "two", "scene2_bowl"),
        ("lite", "three", "scene2_bowl"),
        ("lite", "twin", "twin-lite/scene2_bowl"),
        ("libero", "two", "occlusion/scene7_mug"),
        ("libero", "twin", "twin/scene7_mug"),
    ],
)
def test_each_arm_scores_its_task_with_its_cameras(tmp_path, look, arm, task):
    gap = _module()
    stem = task.rsplit("/", 1)[-1]
    a = gap.Arm(tmp_path, stem, look, arm, gap.Recipe())
    assert a.task == task
    suite = gap.LOOKS[look]
    want = ("agentview", "wrist") + ((_best(suite, stem),) if arm == "three" else ())
    assert a.cameras == want
    assert a.score == run_dir(tmp_path, suite, stem, arm)  # where tools/gap_table.py looks
    # two and three learn from one dataset; the twin from its own
    assert a.data.name == ("data-twin" if arm == "twin" else "data")


def test_the_three_camera_view_follows_the_look(tmp_path):
    gap = _module()
    lite = gap.Arm(tmp_path, "scene4_drawer", "lite", "three", gap.Recipe()).cameras[-1]
    libero = gap.Arm(tmp_path, "scene4_drawer", "libero", "three", gap.Recipe()).cameras[-1]
    assert (lite, libero) == (_best("occlusion-lite", "scene4_drawer"),
                              _best("occlusion", "scene4_drawer"))  # fmt: skip


def test_a_task_without_a_twin_is_refused_with_the_reason(tmp_path, capsys):
    gap = _module()
    assert gap.main(["--task", "scene1_bowl", "--inputs", "twin", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "twin-lite has no task scene1_bowl" in err and "no occluder to move" in err
    assert list(tmp_path.iterdir()) == []


def test_resuming_with_another_recipe_is_refused(tmp_path):
    gap = _module()
    first = gap.Arm(tmp_path, "scene2_bowl", "lite", "two", gap.Recipe(demos=2, holdout=0))
    first.dir.mkdir(parents=True)
    first.check_recipe()
    first.check_recipe()  # the same recipe resumes
    again = gap.Arm(tmp_path, "scene2_bowl", "lite", "two", replace(first.recipe, steps=9))
    with pytest.raises(gap.UsageError, match=r"another recipe \(steps differ\)"):
        again.check_recipe()


def test_holdout_must_leave_demonstrations_to_train(tmp_path, capsys):
    gap = _module()
    with pytest.raises(SystemExit) as exc:
        gap.main(["--task", "scene2_bowl", "--inputs", "two", "--demos", "2", "--out",
                  str(tmp_path)])  # fmt: skip
    assert exc.value.code == 2
    assert "--holdout 10 leaves no demonstration of 2" in capsys.readouterr().err


def test_recipe_table_names_steps_wall_time_and_dataset():
    gap = _module()
    rec = {"task": "scene2_bowl", "training_steps": 3, "training_seconds": 12,
           "dataset_sha256": "ab" * 32, "command": "bench/gap.sh --task scene2_bowl"}  # fmt: skip
    table = gap.recipes_table({"ACT Two": rec}).splitlines()
    assert (
        table[-1]
        == "| ACT Two | scene2_bowl | 3 | 12 | abababababab | `bench/gap.sh --task scene2_bowl` |"
    )


def test_tree_sha256_sees_names_and_bytes(tmp_path):
    gap = _module()
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x").write_text("1")
    before = gap.tree_sha256(tmp_path)
    (tmp_path / "a" / "x").rename(tmp_path / "a" / "y")
    renamed = gap.tree_sha256(tmp_path)
    (tmp_path / "a" / "y").write_text("2")
    assert len({before, renamed, gap.tree_sha256(tmp_path)}) == 3


@pytest.mark.slow
def test_tiny_arms_end_to_end_make_a_gap_table(tmp_path):
    """The README's tiny command for two arms (a few minutes on a CPU): boards and the table."""
    gap = _module()
    tiny = ["--task", "scene2_bowl", "--out", str(tmp_path), "--demos", "2", "--holdout", "0",
            "--steps", "2", "--minutes", "5", "--episodes", "1",
            "--step-timeout", "600"]  # fmt: skip  (a loaded machine: not a speed test)
    for arm in ("two", "twin"):
        assert gap.main([*tiny, "--inputs", arm]) == 0
    rows = json.loads((tmp_path / "boards/twin-lite-scene2_bowl/recipes.json").read_text())
    (rec,) = rows.values()
    assert (rec["task"], rec["training_steps"]) == ("twin-lite/scene2_bowl", 2)
    spec = importlib.util.spec_from_file_location("gap_table", ROOT / "tools/gap_table.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    assert tool.main([str(tmp_path), "--out", str(tmp_path / "table")]) == 0
    (row,) = json.loads((tmp_path / "table/gap.json").read_text())["rows"]
    assert row["occlusion_gap"]["pairs"] == 1 and "third_view_recovery" not in row


def test_frames_carry_their_cameras_in_order(tmp_path):
    import numpy as np

    gap = _module()
    fs = gap._first_success()
    n, rng = 6, np.random.default_rng(0)
    images = rng.integers(0, 255, (n, 3, 8, 8, 3), dtype=np.uint8)
    common = {
        "state": np.zeros((n, 8), np.float32),
        "action": np.zeros((n, 7), np.float32),
        "episode": np.zeros(n, np.int32),
        "seeds": np.array([0]),
        "image_size": np.array(8),
    }
    cameras = np.array(["agentview", "wrist", "ring_060"])
    np.savez(tmp_path / "three.npz", images=images, cameras=cameras, **common)
    frames = fs.Frames(tmp_path / "three.npz", chunk=2)
    batch = frames.batch(np.array([4]))
    assert frames.cameras == ("agentview", "wrist", "ring_060")
    ring = batch["observation.images.ring_060"].numpy()[0]
    assert np.allclose(ring, images[4, 2].transpose(2, 0, 1) / 255)
    assert set(frames.stats()) >= {"observation.images.ring_060"}
    np.savez(tmp_path / "old.npz", images=images[:, :2], **common)  # before cameras were stored
    assert fs.Frames(tmp_path / "old.npz", chunk=2).cameras == ("agentview", "wrist")


def test_the_default_recipe_trains_a_fixed_number_of_steps():
    """Arms are compared at equal training: a wall-clock budget would give an arm trained on
    a busy machine fewer steps than one trained on a quiet one."""
    r = _module().Recipe()
    assert r.steps == 3000
    assert r.minutes * 60 >= r.steps / 0.5  # the cap leaves room for 0.5 steps/s
