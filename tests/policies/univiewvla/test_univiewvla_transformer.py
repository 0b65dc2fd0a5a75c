import pytest
import torch

from occbench.policies.univiewvla.errors import UniviewVLAError
from occbench.policies.univiewvla.transformer import (
    CausalTransformer,
    TransformerConfig,
    generate,
)

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def model() -> CausalTransformer:
    torch.manual_seed(0)
    return CausalTransformer(TransformerConfig(vocab_size=97, max_len=256)).eval()


def test_cached_incremental_logits_equal_full_forward(model):
    ids = torch.randint(0, 97, (3, 60), generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        full, _ = model(ids)
        parts, cache = [], None
        for lo, hi in ((0, 25), (25, 40), *((i, i + 1) for i in range(40, 60))):
            logits, cache = model(ids[:, lo:hi], cache)
            parts.append(logits)
    assert cache.length == 60
    torch.testing.assert_close(torch.cat(parts, dim=1), full, atol=1e-5, rtol=1e-5)


def test_model_is_causal(model):
    ids = torch.randint(0, 97, (1, 30), generator=torch.Generator().manual_seed(2))
    changed = ids.clone()
    changed[0, 20:] = (changed[0, 20:] + 1) % 97
    with torch.no_grad():
        a, _ = model(ids)
        b, _ = model(changed)
    torch.testing.assert_close(a[:, :20], b[:, :20])
    assert not torch.allclose(a[:, 20:], b[:, 20:])


def test_greedy_generation_matches_full_forward_argmax(model):
    prompt = torch.randint(0, 97, (2, 12), generator=torch.Generator().manual_seed(3))
    gen = generate(model, prompt, 15)
    assert gen.tokens.shape == (2, 15) and gen.logits.shape == (2, 15, 97)
    seq = torch.cat([prompt, gen.tokens], dim=1)
    with torch.no_grad():
        full, _ = model(seq)
    expected = full[:, 11:-1]
    torch.testing.assert_close(gen.logits, expected, atol=1e-5, rtol=1e-5)
    assert torch.equal(gen.tokens, expected.argmax(-1))
    torch.testing.assert_close(gen.probabilities().sum(-1), torch.ones(2, 15))


def test_constraint_eos_and_sampling(model):
    prompt = torch.zeros(2, 4, dtype=torch.long)

    def only_low(step, tokens):
        mask = torch.zeros(tokens.shape[0], 97, dtype=torch.bool)
        mask[:, 10:13] = True
        if step >= 2:
            mask[:, 5] = True  # eos
        mask[0, 13] = step == 3  # row 0 may also pick token 13, at step 3 only
        return mask

    gen = generate(model, prompt, 8, constraint=only_low, eos_id=5, pad_id=0)
    for row in range(2):
        n = int(gen.lengths[row])
        body = gen.tokens[row, : n - 1] if gen.tokens[row, n - 1] == 5 else gen.tokens[row, :n]
        assert ((body >= 10) & (body <= 13)).all()
        assert (gen.tokens[row, n:] == 0).all()  # pad after eos
    sampled = generate(model, prompt, 6, temperature=1.0,
                       generator=torch.Generator().manual_seed(0))  # fmt: skip
    again = generate(model, prompt, 6, temperature=1.0,
                     generator=torch.Generator().manual_seed(0))  # fmt: skip
    assert torch.equal(sampled.tokens, again.tokens)


def test_too_long_raises(model):
    with pytest.raises(UniviewVLAError, match="max_len=256"):
        model(torch.zeros(1, 257, dtype=torch.long))


@pytest.fixture(scope="module")
def spatial_model() -> CausalTransformer:
    torch.manual_seed(0)
    cfg = TransformerConfig(vocab_size=97, max_len=256, n_spatial=25)
    return CausalTransformer(cfg).eval()


def _spatial_ids(shape, seed):
    g = torch.Generator().manual_seed(seed)
    ids = torch.randint(-1, 25, shape, generator=g)
    return ids.masked_fill(torch.rand(shape, generator=g) < 0.5, -1)


def test_cached_logits_equal_full_forward_with_spatial_inputs(spatial_model):
    ids = torch.randint(0, 97, (3, 50), generator=torch.Generator().manual_seed(4))
    spatial = _spatial_ids((3, 50), 5)
    at = torch.tensor([10, 29, 0])
    with torch.no_grad():
        full, _, sal = spatial_model(ids, spatial=spatial, saliency_at=at)
        plain, _ = spatial_model(ids)
        parts, cache = [], None
        for lo, hi in ((0, 30), *((i, i + 1) for i in range(30, 50))):
            logits, cache = spatial_model(ids[:, lo:hi], cache, spatial=spatial[:, lo:hi])
            parts.append(logits)
        _, _, sal_prefix = spatial_model(ids[:, :30], spatial=spatial[:, :30], saliency_at=at)
    torch.testing.assert_close(torch.cat(parts, dim=1), full, atol=1e-5, rtol=1e-5)
    assert not torch.allclose(plain, full)  # the spatial ids reach the logits
    assert sal.shape == (3, 25)
    torch.testing.assert_close(sal_prefix, sal, atol=1e-5, rtol=1e-5)  # causal: index < 30
    # all -1 spatial ids are exactly no spatial input
    with torch.no_grad():
        none, _ = spatial_model(ids, spatial=torch.full_like(ids, -1))
    assert torch.equal(none, plain)


def test_generation_with_a_prefilled_cache_and_spatial_ids(spatial_model):
    prompt = torch.randint(0, 97, (2, 12), generator=torch.Generator().manual_seed(6))
    spatial = _spatial_ids((2, 12 + 8), 7)
    with torch.no_grad():
        _, cache = spatial_model(prompt[:, :-1], spatial=spatial[:, :11])
    gen = generate(spatial_model, prompt[:, -1:], 8, cache=cache, spatial=spatial[:, 11:])
    seq = torch.cat([prompt, gen.tokens], dim=1)
    with torch.no_grad():
        full, _ = spatial_model(seq, spatial=spatial)
    expected = full[:, 11:-1]
    torch.testing.assert_close(gen.logits, expected, atol=1e-5, rtol=1e-5)
    assert torch.equal(gen.tokens, expected.argmax(-1))
    with pytest.raises(UniviewVLAError, match="spatial ids must be"):
        generate(spatial_model, prompt, 8, spatial=spatial[:, :15])


def test_spatial_inputs_need_a_spatial_model(model):
    ids = torch.zeros(1, 4, dtype=torch.long)
    assert not hasattr(model, "spatial") and not hasattr(model, "saliency")
    with pytest.raises(UniviewVLAError, match="n_spatial=0"):
        model(ids, spatial=torch.zeros_like(ids))
