"""Three-Camera trained with ``--side-view manual`` (issue 14.4): each task's side slot is its
best fixed view from its look's ``suite.json``, the checkpoint keeps the map, scoring uses it."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from occbench import catalog
from occbench.best_view import best_view
from occbench.policies.univiewvla import train as train_mod
from occbench.policies.univiewvla.config import TrainConfig
from occbench.policies.univiewvla.data import Episode
from occbench.policies.univiewvla.errors import UniviewVLAError

torch.set_num_threads(1)
TASKS = ("scene2_bowl", "scene8_moka")


def _fake_datasets(tmp_path, monkeypatch, tasks):
    """Dataset folders that pass TrainConfig's check, their recorded task ids patched in."""
    from occbench.dataset import sidecar

    roots = []
    for task in tasks:
        root = tmp_path / task.replace("/", "_")
        (root / "meta").mkdir(parents=True)
        (root / "meta" / "info.json").write_text("{}")
        roots.append(root)
    ids = {str(r): t for r, t in zip(roots, tasks, strict=True)}
    monkeypatch.setattr(
        sidecar, "read_spec", lambda root: type("S", (), {"task_id": ids[str(root)]})
    )
    return roots


def test_side_plan_takes_each_datasets_task_best_view_of_its_look(tmp_path, monkeypatch):
    tasks = ("scene2_bowl", "occlusion-lite/scene8_moka")
    roots = _fake_datasets(tmp_path, monkeypatch, tasks)
    cfg = TrainConfig(policy="three_camera", datasets=tuple(roots), stage="world",
                      side_view="manual")  # fmt: skip
    by_task, by_root = train_mod.side_plan(cfg)
    want = {t: best_view(t) for t in TASKS}
    assert by_task == want  # ids as runs record them: occlusion-lite/<stem> is <stem>
    assert want == {"scene2_bowl": "ring_120", "scene8_moka": "ring_060"}  # suite.json today
    assert by_root == {str(r.resolve()): want[t] for r, t in zip(roots, TASKS, strict=True)}
    # a chosen ring camera, and the other policies: no per-task plan
    for policy, side in (("three_camera", "ring_300"), ("univiewvla", "manual")):
        other = TrainConfig(policy=policy, datasets=tuple(roots), stage="world", side_view=side)
        assert train_mod.side_plan(other) == ({}, {})
    # episodes get the slot's codes from their own dataset's camera, no copy
    eps = []
    for root in roots:
        codes = {c: torch.full((3, 4), i) for i, c in enumerate(("ring_060", "ring_120"))}
        eps.append(Episode("x", np.zeros((3, 7), np.float32), {}, codes, source=f"{root}#0"))
    train_mod._feed_side(eps, by_root)
    assert eps[0].codes["manual"] is eps[0].codes["ring_120"]
    assert eps[1].codes["manual"] is eps[1].codes["ring_060"]


def test_side_plan_without_a_recorded_best_view_is_one_line(tmp_path, monkeypatch):
    import occbench.best_view as views

    roots = _fake_datasets(tmp_path, monkeypatch, ("occlusion/scene2_bowl",))
    cfg = TrainConfig(policy="three_camera", datasets=tuple(roots), stage="world",
                      side_view="manual")  # fmt: skip
    real = views.best_view
    monkeypatch.setattr(views, "best_view", lambda t: real(t) if t != "occlusion/scene2_bowl"
                        else (_ for _ in ()).throw(views.BestViewError(f"{t}: none")))  # fmt: skip
    with pytest.raises(UniviewVLAError, match="--side-view manual: occlusion/scene2_bowl: none"):
        train_mod.side_plan(cfg)


@pytest.fixture(scope="module")
def two_task_data(tmp_path_factory) -> list[Path]:
    """One 12-step scripted episode each of scene2_bowl and scene8_moka, with the ring."""
    from occbench.collect.session import scripted_demos
    from occbench.replay import ReplayConfig, replay

    root = tmp_path_factory.mktemp("sidemanual")
    out = []
    for task in TASKS:
        scripted_demos(root / f"{task}_demo", task, 1, max_steps=12)
        assert not replay(ReplayConfig(root / f"{task}_demo", root / task), progress=False).failed
        out.append(root / task)
    return out


@pytest.mark.slow  # two datasets collected and ring-replayed, three stages of 2 steps: ~2 min
def test_three_camera_trains_and_scores_with_each_tasks_best_view(two_task_data, tmp_path):
    from occbench.cli import main
    from occbench.policies.univiewvla.checkpoint import load_checkpoint
    from occbench.policies.univiewvla.policy import PolicyConfig, ThreeCameraPolicy
    from occbench.protocol import EpisodeContext

    out = tmp_path / "ckpt"
    data = [a for d in two_task_data for a in ("--dataset", str(d))]
    for stage in ("tokenizer", "world", "action"):
        argv = ["train", "--policy", "three_camera", "--side-view", "manual", *data, "--stage",
                stage, "--out", str(out), "--steps", "2", "--threads", "1"]  # fmt: skip
        if stage != "tokenizer":
            argv += ["--init", str(out)]
        assert main(argv) == 0
    want = {t: best_view(t) for t in TASKS}
    assert set(want.values()) == {"ring_060", "ring_120"}
    model = load_checkpoint(out).model
    assert model.config.side_view == "manual" and dict(model.config.side_views) == want
    assert model.config.input_cameras == ("agentview", "wrist", "manual")
    assert json.loads((out / "training.json").read_text())["side_views"] == want
    policy = ThreeCameraPolicy(PolicyConfig(checkpoint=str(out)))  # the checkpoint's manual
    assert {"ring_060", "ring_120"} <= set(policy.needs.cameras)
    assert "manual" not in policy.needs.cameras  # a slot, not a camera
    rng = np.random.default_rng(0)
    for task in TASKS:
        policy.reset(EpisodeContext(task, catalog.load(task), None, seed=0, init_index=0))
        assert policy.side == want[task]
        obs = {c: rng.integers(0, 256, (128, 128, 3), dtype=np.uint8)
               for c in policy.needs.cameras}  # fmt: skip
        obs["state"] = np.zeros(8)
        assert policy.act(obs).shape == (7,)
    # an action stage on a checkpoint trained with another side view is refused
    argv = ["train", "--policy", "three_camera", "--side-view", "ring_300", *data, "--stage",
            "action", "--out", str(tmp_path / "x"), "--init", str(out), "--steps", "1"]  # fmt: skip
    assert main(argv) == 2
