import numpy as np
import pytest
import torch

from occbench.policies.univiewvla.compression import compress
from occbench.policies.univiewvla.errors import AuxViewError, UniviewVLAError
from occbench.policies.univiewvla.fast import FASTConfig, FASTTokenizer
from occbench.policies.univiewvla.model import UniviewVLA, UniviewVLAConfig
from occbench.policies.univiewvla.saliency import top_positions
from occbench.policies.univiewvla.sequence import IGNORE, ActionExample, Context, WorldExample
from occbench.policies.univiewvla.vocab import Vocabulary

torch.set_num_threads(1)
GRID, K, CODES = 5, 4, 32
VIEWS = ("ring_060", "overhead")
INSTRUCTIONS = ("put the black bowl on the left plate", "turn off the stove")


def _chunks() -> np.ndarray:
    return np.random.default_rng(0).normal(0, 0.2, (60, 10, 7)).cumsum(axis=1)


def _fast() -> FASTTokenizer:
    return FASTTokenizer(FASTConfig(vocab_size=128)).fit(_chunks())


def _model(view_inputs: str = "univiewvla", seed: int = 0) -> UniviewVLA:
    fast = _fast()
    cfg = UniviewVLAConfig.tiny(grid=GRID, compact_k=K, aux_views=VIEWS, view_inputs=view_inputs,
                                max_len=512)  # fmt: skip
    vocab = Vocabulary.fit(INSTRUCTIONS, VIEWS, CODES, GRID * GRID, fast.vocab_size)
    torch.manual_seed(seed)
    return UniviewVLA(cfg, vocab, fast)


def _context(seed: int, cams=("agentview", "wrist", "ring_120")) -> Context:
    g = torch.Generator().manual_seed(seed)
    frames = {c: torch.randint(0, CODES, (2, GRID * GRID), generator=g) for c in cams}
    return Context(INSTRUCTIONS[seed % 2], frames)


def test_sequence_layout_of_both_stages():
    model = _model()
    v, lay = model.vocab, model.layout
    ctx = _context(0)
    target = torch.arange(25) % CODES
    row = lay.world(WorldExample(ctx, "ring_060", target))
    ids, start = row.ids, row.start
    assert row.spatial is None and row.positions is None and row.saliency_at == -1
    words = v.encode_text("predict 60deg view and put the black bowl on the left plate")
    # the image context first, the view-prefixed prompt after it
    assert ids[0] == v.bos
    p = 1
    for frame, cam in ((0, "agentview"), (0, "wrist"), (1, "agentview"), (1, "wrist")):
        assert ids[p] == v.special("<img>")
        assert ids[p + 1 : p + 26] == v.vq(ctx.frames[cam][frame]).tolist()
        p += 26
    assert ids[: p + 1] == lay.context_ids(ctx) and ids[p] == v.special("<sep>")
    assert ids[p + 1 : p + 1 + len(words)] == words
    p += 1 + len(words)
    assert ids[p] == v.special("<view>") and start == p + 1
    assert ids[start:] == [*v.vq(target).tolist(), v.eos]

    comp = compress(ctx.frames["agentview"][1], target, torch.randn(CODES, 4), k=K)
    fast_ids = [3, 1, 4]
    row2 = lay.action(ActionExample(ctx, fast_ids, "ring_060", comp))
    ids2, start2 = row2.ids, row2.start
    assert ids2[:start2] == ids[:start]
    # <view> c_j1 .. c_jK <act> a.. <eos>: K code tokens, no position tokens
    assert v.unshift(torch.tensor(ids2[start2 : start2 + K]), "vq").tolist() == comp.codes.tolist()
    assert ids2[start2 + K :] == [v.special("<act>"), *v.act(torch.tensor(fast_ids)).tolist(),
                                  v.eos]  # fmt: skip
    assert len(ids2) == start2 + K + 1 + len(fast_ids) + 1
    # <view> carries j1, code s carries j(s+1), the last code and the rest none
    pos = comp.positions.tolist()
    assert len(row2.spatial) == len(ids2)
    assert row2.spatial[start2 - 1 : start2 + K - 1] == pos
    assert set(row2.spatial[: start2 - 1]) == {-1} and set(row2.spatial[start2 + K - 1 :]) == {-1}
    assert row2.positions == pos and row2.saliency_at == start2 - 2
    batch = lay.collate([row, row2])
    assert batch.ids.shape == (2, len(ids))
    assert (batch.labels[1, len(ids2) :] == IGNORE).all() and (batch.ids[1, len(ids2) :] == 0).all()
    assert batch.labels[0, start - 1] == IGNORE and batch.labels[0, start] == ids[start]
    assert (batch.spatial[0] == -1).all() and batch.spatial[1, : len(ids2)].tolist() == row2.spatial
    assert batch.saliency_at.tolist() == [-1, start2 - 2]
    assert batch.saliency[0].sum() == 0 and batch.saliency[1].nonzero()[:, 0].tolist() == pos


def test_baselines_differ_only_in_inputs():
    two, three = _model("two_camera"), _model("three_camera")
    ctx = _context(1)
    ex = ActionExample(ctx, [5, 6])
    (ids2, s2), (ids3, s3) = ((m.layout.action(ex).ids, m.layout.action(ex).start)
                              for m in (two, three))  # fmt: skip
    img = two.vocab.special("<img>")
    assert ids2.count(img) == 4 and ids3.count(img) == 6
    assert ids2[s2 - 1] == two.vocab.special("<act>") and len(ids3) - len(ids2) == 2 * 26
    # <bos> images <sep> instruction <act>: the bare instruction follows the images
    words = two.vocab.encode_text(ctx.instruction)
    assert ids2[s2 - 2 - len(words) : s2] == [two.vocab.special("<sep>"), *words,
                                              two.vocab.special("<act>")]  # fmt: skip
    assert ids2[: s2 - 1 - len(words)] == two.layout.context_ids(ctx)
    assert three.config.input_cameras == ("agentview", "wrist", "ring_120")
    with pytest.raises(AuxViewError, match="no generated view"):
        two.action_batch([ActionExample(ctx, [5], "ring_060", None)])
    pred = two.act(ctx)
    assert pred.view is None and pred.compact is None and pred.chunk.shape == (10, 7)
    # only univiewvla has the spatial embedding and saliency head: baseline keys unchanged
    extra = {"spatial.weight", "saliency.weight", "saliency.bias"}
    keys = set(_model().transformer.state_dict())
    assert extra <= keys and set(two.transformer.state_dict()) == keys - extra
    assert set(three.transformer.state_dict()) == keys - extra


def test_generation_follows_the_grammar_untrained():
    model = _model(seed=3)
    ctx = _context(2)
    view = model.predict_view(ctx, "overhead")
    pos = view.positions.tolist()
    assert len(pos) == K and pos == sorted(set(pos)) and 0 <= pos[0] and pos[-1] < 25
    assert pos == top_positions(model.saliency(ctx, "overhead")[None], K)[0].tolist()
    assert ((view.codes >= 0) & (view.codes < CODES)).all()
    assert view.generation.tokens.shape == (1, K)  # K generated tokens, no position tokens
    start, stop = model.vocab.block("vq")
    assert ((view.generation.tokens >= start) & (view.generation.tokens < stop)).all()
    full = model.predict_view(ctx, "overhead", full=True)
    assert full.codes.shape == (25,) and full.generation.tokens[0, 25] == model.vocab.eos
    preds = model.action_distributions(ctx, list(VIEWS))
    for p in preds.values():
        assert p.compact.codes.shape == (K,) and p.compact.positions.shape == (K,)
        assert 1 <= len(p.action_ids) <= model.config.max_action_tokens
        assert p.probs.shape == (len(p.action_ids), model.fast.vocab_size)
        assert 0.0 < p.entropy <= np.log(model.fast.vocab_size) + 1e-6
        single = model.act(ctx, p.view)  # the batched round equals one view at a time
        assert single.action_ids == p.action_ids
        assert single.entropy == pytest.approx(p.entropy, abs=1e-4)
    with pytest.raises(AuxViewError, match="not a candidate"):
        model.predict_view(ctx, "ring_240")


def test_tiny_model_overfits_and_reproduces_its_targets():
    model = _model()
    fast = model.fast
    world, action, expected = [], [], []
    embed = torch.randn(CODES, 8, generator=torch.Generator().manual_seed(0))
    for i in range(4):
        ctx = _context(10 + i)
        view = VIEWS[i % 2]
        nxt = torch.randint(0, CODES, (25,), generator=torch.Generator().manual_seed(i))
        chunk = _chunks()[i]
        comp = compress(ctx.frames["agentview"][1], nxt, embed, k=K)
        world.append(WorldExample(ctx, view, nxt))
        action.append(ActionExample(ctx, fast.encode(chunk), view, comp))
        expected.append((ctx, view, nxt, comp, fast.encode(chunk)))
    wb, ab = model.world_batch(world), model.action_batch(action)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    for _ in range(80):  # (about 0.03 per stage after 80 steps with this seed)
        loss = model.loss(wb) + model.loss(ab)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert model.loss(wb).item() < 0.1 and model.loss(ab).item() < 0.1
    for ctx, view, nxt, comp, ids in expected:
        pred = model.act(ctx, view)
        assert pred.action_ids == ids
        assert pred.compact.positions.tolist() == comp.positions.tolist()
        assert pred.compact.codes.tolist() == comp.codes.tolist()
        assert np.array_equal(pred.chunk, fast.decode(ids))
        assert pred.entropy < 0.5
        assert model.predict_view(ctx, view, full=True).codes.tolist() == nxt.tolist()


def test_compact_grammar_is_k_codes_then_actions():
    model = _model(seed=4)
    v, grammar = model.vocab, model.layout.view_constraint(full=False)
    assert grammar.view_len == K and grammar.action_start == K + 1
    assert grammar.max_len == K + 1 + model.config.max_action_tokens + 1
    tokens = torch.zeros(2, 0, dtype=torch.long)
    vq, act = v.block("vq"), v.block("act")
    for step in range(K):
        allowed = grammar(step, tokens).nonzero()[:, 1].unique().tolist()
        assert allowed == list(range(*vq))
    assert grammar(K, tokens).nonzero()[:, 1].unique().tolist() == [v.special("<act>")]
    assert grammar(K + 1, tokens).nonzero()[:, 1].unique().tolist() == list(range(*act))
    assert v.eos in grammar(K + 2, tokens).nonzero()[:, 1].tolist()
    gen = model.action_distributions(_context(5), ["ring_060"])["ring_060"]
    assert gen.compact.codes.shape == (K,) and len(gen.action_ids) >= 1


def test_generation_uses_the_saliency_heads_top_k_as_spatial_inputs():
    model = _model(seed=5).eval()
    chosen = [3, 7, 11, 20]
    with torch.no_grad():
        model.transformer.saliency.weight.zero_()
        model.transformer.saliency.bias.fill_(-1.0)
        model.transformer.saliency.bias[chosen[::-1]] = torch.tensor([4.0, 3.0, 2.0, 1.0])
        model.transformer.spatial.weight.mul_(100.0)  # positions matter to the codes
    ctx = _context(6)
    view = model.predict_view(ctx, "ring_060")
    assert view.positions.tolist() == chosen
    # the generated codes' logits are those of one forward over <view> c1..cK with
    # spatial ids j1..jK on <view>, c1..c(K-1)
    prompt = model.layout.view_prompt(ctx, "ring_060")
    seq = torch.tensor([prompt + model.vocab.vq(view.codes).tolist()])
    spatial = torch.full_like(seq, -1)
    spatial[0, len(prompt) - 1 : len(prompt) - 1 + K] = torch.tensor(chosen)
    with torch.no_grad():
        logits, _ = model.transformer(seq, spatial=spatial)
    expected = logits[0, len(prompt) - 1 : len(prompt) - 1 + K]
    got = view.generation.logits[0]
    start, stop = model.vocab.block("vq")
    torch.testing.assert_close(got[:, start:stop], expected[:, start:stop], atol=1e-4, rtol=1e-4)
    assert (got[:, :start] == float("-inf")).all() and (got[:, stop:] == float("-inf")).all()
    # without the spatial ids the codes' logits differ: they do condition on the positions
    with torch.no_grad():
        plain, _ = model.transformer(seq)
    assert not torch.allclose(plain[0, len(prompt) - 1 : len(prompt) - 1 + K], expected)
    # a batched round lets each view pick its own positions
    preds = model.action_distributions(ctx, list(VIEWS))
    assert all(p.compact.positions.tolist() == chosen for p in preds.values())


def _uncached_action_probs(model, ctx, view, pred, full=False) -> torch.Tensor:
    """The action distributions of one uncached forward over the whole generated sequence."""
    v, lay = model.vocab, model.layout
    prompt = lay.action_prompt(ctx) if view is None else lay.view_prompt(ctx, view)
    body = [] if view is None else [*v.vq(pred.compact.codes).tolist(), v.special("<act>")]
    seq = torch.tensor([prompt + body + v.act(torch.tensor(pred.action_ids)).tolist()])
    spatial = None
    if view is not None and not full:
        spatial = torch.full_like(seq, -1)
        spatial[0, len(prompt) - 1 : len(prompt) - 1 + K] = pred.compact.positions
    with torch.no_grad():
        logits = model.transformer(seq, spatial=spatial)[0][0]
    first = len(prompt) - 1 + len(body)  # the hidden state that predicts the first action
    start, stop = v.block("act")
    return logits[first : first + len(pred.action_ids), start:stop].softmax(-1)


def test_a_shared_context_cache_gives_the_uncached_sequence():
    model = _model(seed=7).eval()
    ctx = _context(8)
    shared = model.encode_context(ctx)
    assert shared.length == len(model.layout.context_ids(ctx)) == 1 + 4 * 26 + 1
    for full in (False, True):
        # views: the generated tokens' logits are those of one uncached forward
        view = model.predict_view(ctx, "ring_060", full=full, cache=shared)
        fresh = model.predict_view(ctx, "ring_060", full=full)
        assert torch.equal(view.generation.tokens, fresh.generation.tokens)
        prompt = model.layout.view_prompt(ctx, "ring_060")
        seq = torch.tensor([prompt + model.vocab.vq(view.codes).tolist()])
        n = view.codes.numel()
        spatial = None
        if not full:
            assert view.positions.tolist() == top_positions(
                model.saliency(ctx, "ring_060")[None], K)[0].tolist()  # fmt: skip
            spatial = torch.full_like(seq, -1)
            spatial[0, len(prompt) - 1 : len(prompt) - 1 + K] = view.positions
        with torch.no_grad():
            logits = model.transformer(seq, spatial=spatial)[0][0, len(prompt) - 1 :]
        start, stop = model.vocab.block("vq")
        torch.testing.assert_close(view.generation.logits[0, :n, start:stop],
                                   logits[:n, start:stop], atol=1e-5, rtol=1e-5)  # fmt: skip
        # actions after the view: the same distributions as the uncached sequence
        pred = model.action_distributions(ctx, ["overhead"], full=full, cache=shared)["overhead"]
        torch.testing.assert_close(pred.probs, _uncached_action_probs(model, ctx, "overhead",
                                   pred, full), atol=1e-5, rtol=1e-5)  # fmt: skip
    # the shared cache is copied, never extended: it still holds the context alone
    assert shared.length == 1 + 4 * 26 + 1
    two = _model("two_camera", seed=7).eval()
    pred = two.action_distributions(ctx, [None], cache=two.encode_context(ctx))[None]
    torch.testing.assert_close(pred.probs, _uncached_action_probs(two, ctx, None, pred),
                               atol=1e-5, rtol=1e-5)  # fmt: skip
    with pytest.raises(UniviewVLAError, match="another context"):
        model.predict_view(_context(9), "ring_060", cache=shared)


def test_views_with_prompts_of_different_lengths_equal_one_at_a_time(monkeypatch):
    from occbench.policies.univiewvla import sequence

    views = ("ring_060", "ring_120", "overhead")
    fast = _fast()
    cfg = UniviewVLAConfig.tiny(grid=GRID, compact_k=K, aux_views=views, max_len=512)
    vocab = Vocabulary.fit(INSTRUCTIONS, views, CODES, GRID * GRID, fast.vocab_size)
    torch.manual_seed(8)
    model = UniviewVLA(cfg, vocab, fast).eval()
    real = sequence.task_prompt
    longer = lambda view, text: real(view, text) + (" from above" if view == "overhead" else "")  # noqa: E731
    monkeypatch.setattr(sequence, "task_prompt", longer)
    ctx = _context(10)
    lengths = [len(model.layout.suffix(ctx, v)) for v in views]
    assert lengths[0] == lengths[1] and lengths[2] == lengths[0] + 2
    for full in (False, True):
        preds = model.action_distributions(ctx, list(views), full=full)
        assert list(preds) == list(views)
        for view, pred in preds.items():
            alone = model.act(ctx, view, full=full)
            assert alone.action_ids == pred.action_ids
            assert alone.compact.codes.tolist() == pred.compact.codes.tolist()
            assert alone.compact.positions.tolist() == pred.compact.positions.tolist()
            torch.testing.assert_close(alone.probs, pred.probs, atol=1e-5, rtol=1e-5)
            torch.testing.assert_close(pred.probs, _uncached_action_probs(model, ctx, view,
                                       pred, full), atol=1e-5, rtol=1e-5)  # fmt: skip


def test_given_view_tokens_reproduce_the_generated_ones():
    """The oracle's path: the tokens the model generated itself, fed back as given, give
    the same actions; other tokens give other action distributions."""
    model = _model().eval()
    ctx = _context(3, ("agentview", "wrist"))
    generated = model.action_distributions(ctx, ["ring_060"])["ring_060"]
    given = model.actions_given_views(ctx, {"ring_060": generated.compact})["ring_060"]
    assert given.view == "ring_060" and given.compact is generated.compact
    assert given.action_ids == generated.action_ids
    assert torch.allclose(given.probs, generated.probs, atol=1e-5)
    assert given.entropy == pytest.approx(generated.entropy, abs=1e-5)
    other = compress(torch.zeros(25, dtype=torch.long), torch.arange(25) % CODES,
                     torch.randn(CODES, 4), k=K)  # fmt: skip
    moved = model.actions_given_views(ctx, {"ring_060": other})["ring_060"]
    assert not torch.allclose(moved.probs[0], generated.probs[0], atol=1e-4)
    full = model.actions_given_views(ctx, {"overhead": torch.arange(25) % CODES})["overhead"]
    assert full.compact.positions.tolist() == list(range(25)) and len(full.action_ids) >= 1
    with pytest.raises(AuxViewError, match="has no auxiliary view to be given"):
        _model("two_camera").actions_given_views(ctx, {"ring_060": other})
