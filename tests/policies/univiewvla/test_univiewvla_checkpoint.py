import json

import numpy as np
import pytest
import torch

from occbench.policies.univiewvla.checkpoint import load_checkpoint, save_checkpoint
from occbench.policies.univiewvla.errors import CheckpointError
from occbench.policies.univiewvla.fast import FASTConfig, FASTTokenizer
from occbench.policies.univiewvla.model import UniviewVLA, UniviewVLAConfig
from occbench.policies.univiewvla.sequence import Context
from occbench.policies.univiewvla.vocab import Vocabulary
from occbench.policies.univiewvla.vq import VQVAE, VQConfig

torch.set_num_threads(1)


def _model() -> UniviewVLA:
    chunks = np.random.default_rng(0).normal(0, 0.2, (40, 10, 7)).cumsum(axis=1)
    fast = FASTTokenizer(FASTConfig(vocab_size=96)).fit(chunks)
    cfg = UniviewVLAConfig.tiny(grid=5, compact_k=4, aux_views=("ring_060", "overhead"),
                                max_len=512)  # fmt: skip
    vocab = Vocabulary.fit(["turn off the stove"], cfg.aux_views, 256, 25, fast.vocab_size)
    torch.manual_seed(0)
    return UniviewVLA(cfg, vocab, fast).eval()


def test_save_load_gives_identical_outputs(tmp_path):
    model = _model()
    torch.manual_seed(1)
    vq = VQVAE(VQConfig.tiny(grid=5)).eval()
    save_checkpoint(tmp_path, model, vq)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["config.json", "fast", "model.safetensors", "vocab.json", "vq.safetensors"]
    assert json.loads((tmp_path / "config.json").read_text())["model"]["grid"] == 5
    loaded = load_checkpoint(tmp_path)
    assert loaded.model.config == model.config and loaded.vq.config == vq.config
    images = torch.randint(0, 256, (2, 128, 128, 3), dtype=torch.uint8)
    assert torch.equal(loaded.vq.encode(images), vq.encode(images))
    codes = vq.encode(images)
    ctx = Context("turn off the stove", {"agentview": codes, "wrist": codes.flip(0)})
    ids = torch.tensor([model.layout.view_prompt(ctx, "overhead")])
    with torch.no_grad():
        assert torch.equal(loaded.model.transformer(ids)[0], model.transformer(ids)[0])
    a, b = model.act(ctx, "ring_060"), loaded.model.act(ctx, "ring_060")
    assert a.action_ids == b.action_ids and np.array_equal(a.chunk, b.chunk)
    assert a.entropy == b.entropy


def test_missing_files_raise(tmp_path):
    with pytest.raises(CheckpointError, match="config.json is missing"):
        load_checkpoint(tmp_path)
    save_checkpoint(tmp_path, _model())
    (tmp_path / "model.safetensors").write_bytes(b"")
    with pytest.raises(CheckpointError, match="not a readable safetensors file"):
        load_checkpoint(tmp_path)


def test_a_univiewvla_checkpoint_without_the_saliency_head_says_so(tmp_path):
    from safetensors.torch import load_file, save_file

    save_checkpoint(tmp_path, _model())
    state = load_file(str(tmp_path / "model.safetensors"))
    assert state["spatial.weight"].shape == (25, 64) and state["saliency.weight"].shape == (25, 64)
    old = {k: v for k, v in state.items() if not k.startswith(("spatial.", "saliency."))}
    save_file(old, str(tmp_path / "model.safetensors"))
    with pytest.raises(CheckpointError, match="saved before compact views"):
        load_checkpoint(tmp_path)


def test_a_prompt_first_checkpoint_is_refused_with_retrain(tmp_path):
    save_checkpoint(tmp_path, _model())
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["format"] == 3
    (tmp_path / "config.json").write_text(json.dumps({**config, "format": 1}))
    with pytest.raises(CheckpointError, match="prompt before the image context.*retrain"):
        load_checkpoint(tmp_path)


def test_a_min_max_one_step_checkpoint_is_refused_with_retrain(tmp_path):
    save_checkpoint(tmp_path, _model())
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["model"]["interval"] == 10  # the world model's t -> t+k travels with it
    assert load_checkpoint(tmp_path).model.config.interval == 10
    (tmp_path / "config.json").write_text(json.dumps({**config, "format": 2}))
    with pytest.raises(CheckpointError, match="format-2.*min-max.*retrain from the tokenizer"):
        load_checkpoint(tmp_path)
