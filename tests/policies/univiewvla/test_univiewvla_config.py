"""TrainConfig's schedules: the paper's in ``base``, a real cosine, the batch split by rank."""

import math
from pathlib import Path

import pytest

from occbench.policies.univiewvla.config import TrainConfig, cosine_lr
from occbench.policies.univiewvla.errors import UniviewVLAError


@pytest.fixture(autouse=True)
def _dataset(tmp_path, monkeypatch):
    """A folder that passes TrainConfig's dataset check (meta/info.json), as ./data."""
    (tmp_path / "data" / "meta").mkdir(parents=True)
    (tmp_path / "data" / "meta" / "info.json").write_text("{}")
    monkeypatch.chdir(tmp_path)


def _config(**kw) -> TrainConfig:
    return TrainConfig("univiewvla", (Path("data"),), kw.pop("stage", "world"), **kw)


def test_base_is_the_papers_schedule():
    world, action = _config(size="base"), _config(size="base", stage="action")
    assert (world.n_steps, action.n_steps) == (30000, 24000)  # Appendix A
    assert world.global_batch == 8 and world.learning_rates == (8e-5, 5e-6)
    tiny = _config()
    assert (tiny.n_steps, tiny.global_batch, tiny.learning_rates) == (200, 4, (3e-4, 3e-5))


def test_the_cosine_at_start_quarter_middle_and_end():
    lr, lo, n = 8e-5, 5e-6, 30000
    assert cosine_lr(0, n, lr, lo) == pytest.approx(8e-5, rel=1e-12)
    assert cosine_lr(n - 1, n, lr, lo) == pytest.approx(5e-6, rel=1e-12)
    # steps 0 .. 29999: the middle is 14999.5, between two steps
    assert cosine_lr(14999, n, lr, lo) == pytest.approx(4.25e-5, rel=1e-4)
    assert cosine_lr(5, 11, lr, lo) == pytest.approx(4.25e-5, rel=1e-12)
    quarter = 5e-6 + 7.5e-5 * 0.5 * (1 + math.cos(math.pi / 4))
    assert cosine_lr(25, 101, lr, lo) == pytest.approx(quarter, rel=1e-12)
    assert cosine_lr(1, 11, lr, lo) < cosine_lr(0, 11, lr, lo)  # decreasing from the start
    assert cosine_lr(40, 11, lr, lo) == cosine_lr(10, 11, lr, lo)  # held past the end
    assert cosine_lr(0, 1, lr, lo) == lr


def test_the_global_batch_is_split_across_ranks():
    cfg = _config(size="base")
    assert [cfg.rank_batch(w) for w in (1, 2, 4, 8)] == [8, 4, 2, 1]
    with pytest.raises(UniviewVLAError, match="global batch 8 does not split over 3"):
        cfg.rank_batch(3)
    assert _config(batch_size=6).rank_batch(3) == 2


def test_schedules_refuse_nonsense():
    with pytest.raises(UniviewVLAError, match="--lr-min 0.01 is above --lr 0.001"):
        _config(lr=1e-3, lr_min=1e-2)
    with pytest.raises(UniviewVLAError, match="--batch-size must be at least 1"):
        _config(batch_size=0)
    with pytest.raises(UniviewVLAError, match="--interval must be at least 1"):
        _config(interval=0)
    with pytest.raises(UniviewVLAError, match="--lr must be a finite rate"):
        _config(lr=float("nan"))
    assert _config(lr=1e-5).learning_rates == (1e-5, 1e-5)  # the preset's end never above


def test_the_readme_states_bases_parameter_count():
    """The README's "28.6M" is the real model class at ``--config base`` (the six lite
    instructions, the five LIBERO ring views, a 1024-code VQ, a 1024-token FAST)."""
    import re
    from pathlib import Path

    import numpy as np

    from occbench import catalog
    from occbench.policies.univiewvla.fast import FASTConfig, FASTTokenizer
    from occbench.policies.univiewvla.model import UniviewVLA, UniviewVLAConfig
    from occbench.policies.univiewvla.vocab import Vocabulary

    chunks = np.random.default_rng(0).normal(0, 0.2, (200, 10, 7)).cumsum(axis=1)
    fast = FASTTokenizer(FASTConfig(vocab_size=1024)).fit(chunks)
    cfg = UniviewVLAConfig.base()
    langs = [catalog.load(t).language for t in catalog.task_files("occlusion-lite")]
    vocab = Vocabulary.fit(langs, cfg.aux_views, 1024, cfg.grid**2, fast.vocab_size)
    n = sum(p.numel() for p in UniviewVLA(cfg, vocab, fast).parameters())
    readme = (Path(__file__).resolve().parents[3] / "README.md").read_text()
    (stated,) = re.findall(r"`--config base` is a ([0-9.]+)M-parameter", readme)
    assert stated == f"{n / 1e6:.1f}" == "28.6"
