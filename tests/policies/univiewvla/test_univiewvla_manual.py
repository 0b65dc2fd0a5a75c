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
    import occbench.suite.views as views

    monkeypatch.setattr(views, "best_views", lambda suite="occlusion-lite": dict(BEST))
    monkeypatch.setattr(views, "best_view", lambda task: BEST[task])


def _checkpoint(path, kind: str):
    chunks = np.random.default_rng(0).normal(0, 0.2, (40, 10, 7)).cumsum(axis=1)
    fast = FASTTokenizer(FASTConfig(vocab_size=96)).fit(chunks)
    cfg = UniviewVLAConfig.tiny(grid=5, compact_k=4, aux_views=("ring_060", "ring_120", "ring_240"),
                                max_len=512, view_inputs=kind, side_view="ring_060")  # fmt: skip
    vocab = Vocabulary.fit([catalog.load("scene2_bowl").language,
                            catalog.load("scene8_moka").language],
                           cfg.aux_views, 256, 25, fast.vocab_size)  # fmt: skip
    torch.manual_seed(0)
    save_checkpoint(path, UniviewVLA(cfg, vocab, fast).eval(), VQVAE(VQConfig.tiny(grid=5)).eval())
    return str(path)


def _ctx(task: str) -> EpisodeContext:
    return EpisodeContext(task, catalog.load(task), None, seed=0, init_index=0)


def test_three_camera_feeds_each_tasks_best_view_in_the_side_views_place(tmp_path, best):
    ckpt = _checkpoint(tmp_path, "three_camera")
    policy = ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view="manual"))
    assert policy.needs.cameras == ("agentview", "wrist", "ring_120", "ring_240")
    rng = np.random.default_rng(1)
    obs = {c: rng.integers(0, 256, (128, 128, 3), dtype=np.uint8) for c in policy.needs.cameras}
    seen = []
    policy.context = lambda o: seen.append(o) or policy.__class__.context(policy, o)
    for task in ("scene8_moka", "scene2_bowl"):
        policy.reset(_ctx(task))
        assert policy.side == BEST[task]
        policy.act(obs)
        np.testing.assert_array_equal(seen[-1]["ring_060"], obs[BEST[task]])
    # the checkpoint's own side view by default, a chosen one on request
    plain = ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt))
    assert plain.needs.cameras == ("agentview", "wrist", "ring_060")
    fixed = ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view="ring_300"))
    assert fixed.needs.cameras == ("agentview", "wrist", "ring_300")
    with pytest.raises(PolicyError, match="side_view='left'"):
        ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view="left"))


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
    import occbench.suite.views as views

    monkeypatch.setattr(views, "best_views", lambda suite="occlusion-lite": {})
    ckpt = _checkpoint(tmp_path, "three_camera")
    with pytest.raises(PolicyError, match="certify --suite occlusion-lite --record"):
        ThreeCameraPolicy(PolicyConfig(checkpoint=ckpt, side_view="manual"))
