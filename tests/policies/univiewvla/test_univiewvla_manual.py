"""The best fixed view per task: Three-Camera's side_view=manual and UniviewVLA's views=manual."""

import numpy as np
import pytest
import torch

from occbench import catalog
from occbench.policies.registry import PolicyError
from occbench.policies.univiewvla.checkpoint import save_checkpoint
from occbench.policies.univiewvla.fast import FASTConfig, FASTTokenizer
from occbench.policies.univiewvla.model import UniviewVLA, UniviewVLAConfig
from occbench.policies.univiewvla.policy import (
    PolicyConfig,
    ThreeCameraPolicy,
    UniviewVLAPolicy,
)
from occbench.policies.univiewvla.vocab import Vocabulary
from occbench.policies.univiewvla.vq import VQVAE, VQConfig
from occbench.protocol import EpisodeContext

torch.set_num_threads(1)
BEST = {"scene2_bowl": "ring_240", "scene8_moka": "ring_120"}


@pytest.fixture
def best(monkeypatch):
    import occbench.best_view as views

    monkeypatch.setattr(views, "best_views", lambda suite="occlusion-lite": dict(BEST))
    monkeypatch.setattr(views, "best_view", lambda task: BEST[task])


def _checkpoint(path, kind: str, side_view: str = "ring_060", side_views: dict | None = None):
    chunks = np.random.default_rng(0).normal(0, 0.2, (40, 10, 7)).cumsum(axis=1)
    fast = FASTTokenizer(FASTConfig(vocab_size=96)).fit(chunks)
    cfg = UniviewVLAConfig.tiny(grid=5, compact_k=4, aux_views=("ring_060", "ring_120", "ring_240"),
                                max_len=512, view_inputs=kind, side_view=side_view,
                                side_views=tuple(sorted((side_views or {}).items())))  # fmt: skip
    vocab = Vocabulary.fit([catalog.load("scene2_bowl").language,
                            catalog.load("scene8_moka").language],
                           cfg.aux_views, 256, 25, fast.vocab_size)  # fmt: skip
    torch.manual_seed(0)
    save_checkpoint(path, UniviewVLA(cfg, vocab, fast).eval(), VQVAE(VQConfig.tiny(grid=5)).eval())
    return str(path)


def _ctx(task: str) -> EpisodeContext:
    return EpisodeContext(task, catalog.load(task), None, seed=0, init_index=0)


def test_three_camera_feeds_each_tasks_best_view_in_the_side_views_place(tmp_path, best):
    ckpt = _checkpoint(tmp_path, "three_camera", "manual", BEST)
    policy = ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view="manual"))
    assert policy.needs.cameras == ("agentview", "wrist", "ring_120", "ring_240")
    rng = np.random.default_rng(1)
    obs = {c: rng.integers(0, 256, (128, 128, 3), dtype=np.uint8) for c in policy.needs.cameras}
    seen = []
    policy.context = lambda o: seen.append(o) or policy.__class__.context(policy, o)
    for task in ("scene8_moka", "scene2_bowl"):
        assert policy.unsupported(task) is None
        policy.reset(_ctx(task))
        assert policy.side == BEST[task]
        policy.act(obs)
        np.testing.assert_array_equal(seen[-1]["manual"], obs[BEST[task]])
    # a fixed-view checkpoint: its own side view, empty or named
    fixed = _checkpoint(tmp_path / "fixed", "three_camera")
    plain = ThreeCameraPolicy(PolicyConfig(checkpoint=fixed))
    assert plain.needs.cameras == ("agentview", "wrist", "ring_060")
    named = ThreeCameraPolicy(PolicyConfig(checkpoint=fixed, side_view="ring_060"))
    assert named.needs.cameras == ("agentview", "wrist", "ring_060")
    assert named.unsupported("scene2_bowl") is None
    with pytest.raises(PolicyError, match="side_view='left'"):
        ThreeCameraPolicy(PolicyConfig(checkpoint=fixed, side_view="left"))


@pytest.mark.parametrize(("trained", "asked"), [("ring_060", "manual"), ("ring_060", "ring_300"),
                                                ("manual", "ring_240")])  # fmt: skip
def test_three_camera_refuses_a_side_view_it_was_not_trained_with(tmp_path, best, trained, asked):
    ckpt = _checkpoint(tmp_path, "three_camera", trained, BEST if trained == "manual" else None)
    with pytest.raises(PolicyError) as err:
        ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view=asked))
    assert str(err.value) == (
        f"side_view={asked}: {ckpt} was trained with side view {trained}; score it with that "
        f"(side_view= empty) or train three_camera with --side-view {asked}"
    )


def test_three_camera_refuses_a_task_whose_best_view_moved_since_training(tmp_path, best):
    # trained when suite.json said ring_060 for scene2_bowl; today it says ring_240
    ckpt = _checkpoint(tmp_path, "three_camera", "manual", {**BEST, "scene2_bowl": "ring_060"})
    policy = ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view="manual"))
    assert policy.unsupported("scene8_moka") is None
    why = policy.unsupported("scene2_bowl")
    assert why == (f"scene2_bowl: {ckpt} was trained with side view ring_060, its suite.json "
                   "now records ring_240 as the best view; train three_camera again with "
                   "--side-view manual")  # fmt: skip
    with pytest.raises(PolicyError, match="was trained with side view ring_060"):
        policy.reset(_ctx("scene2_bowl"))


def test_score_refuses_the_moved_task_before_anything_is_written(tmp_path, best, capsys):
    from occbench.cli import main

    ckpt = _checkpoint(tmp_path / "ck", "three_camera", "manual",
                       {**BEST, "scene2_bowl": "ring_060"})  # fmt: skip
    out = tmp_path / "run"
    argv = ["score", "--policy", "three_camera", "--policy-arg", f"checkpoint={ckpt}",
            "--policy-arg", "side_view=manual", "--tasks", "scene8_moka,scene2_bowl",
            "--episodes", "1", "--out", str(out),
            "--isolation", "none"]  # fmt: skip  (`best` patches this process's views)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scene2_bowl: " in err and "ring_060" in err
    assert not out.exists()


def test_univiewvla_manual_fixes_each_tasks_best_view(tmp_path, best):
    ckpt = _checkpoint(tmp_path, "univiewvla")
    policy = UniviewVLAPolicy(PolicyConfig(checkpoint=ckpt, views="manual"))
    for task in ("scene8_moka", "scene2_bowl"):
        policy.reset(_ctx(task))
        assert policy.selector.config.mode == "fixed"
        assert policy.selector.config.fixed_view == BEST[task]
        assert policy.selector.candidates(0) == (BEST[task],)
    fixed = UniviewVLAPolicy(PolicyConfig(checkpoint=ckpt, views="ring_060"))
    fixed.reset(_ctx("scene8_moka"))
    assert fixed.selector.config.fixed_view == "ring_060"


def test_manual_without_a_recorded_view_says_which_command(tmp_path, monkeypatch):
    import occbench.best_view as views

    monkeypatch.setattr(views, "best_views", lambda suite="occlusion-lite": {})
    ckpt = _checkpoint(tmp_path, "three_camera", "manual")
    with pytest.raises(PolicyError, match="certify --suite occlusion-lite --record"):
        ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view="manual"))
