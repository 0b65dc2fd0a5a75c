import numpy as np
import pytest
import torch

from occbench.policies.univiewvla.compression import compress
from occbench.policies.univiewvla.errors import ViewError
from occbench.policies.univiewvla.fast import FASTConfig, FASTTokenizer
from occbench.policies.univiewvla.model import UniviewVLA, UniviewVLAConfig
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
    ids, start = lay.world(WorldExample(ctx, "ring_060", target))
    words = v.encode_text("predict 60deg view and put the black bowl on the left plate")
    assert ids[: 2 + len(words)] == [v.bos, *words, v.special("<sep>")]
    p = 2 + len(words)
    for frame, cam in ((0, "agentview"), (0, "wrist"), (1, "agentview"), (1, "wrist")):
        assert ids[p] == v.special("<img>")
        assert ids[p + 1 : p + 26] == v.vq(ctx.frames[cam][frame]).tolist()
        p += 26
    assert ids[p] == v.special("<view>") and start == p + 1
    assert ids[start:] == [*v.vq(target).tolist(), v.eos]

    comp = compress(ctx.frames["agentview"][1], target, torch.randn(CODES, 4), k=K)
    fast_ids = [3, 1, 4]
    ids2, start2 = lay.action(ActionExample(ctx, fast_ids, "ring_060", comp))
    assert ids2[:start2] == ids[:start]
    pairs = ids2[start2 : start2 + 2 * K]
    assert v.unshift(torch.tensor(pairs[0::2]), "pos").tolist() == comp.positions.tolist()
    assert v.unshift(torch.tensor(pairs[1::2]), "vq").tolist() == comp.codes.tolist()
    assert ids2[start2 + 2 * K :] == [v.special("<act>"), *v.act(torch.tensor(fast_ids)).tolist(),
                                      v.eos]  # fmt: skip
    batch = lay.collate([(ids, start), (ids2, start2)])
    assert batch.ids.shape == (2, len(ids))
    assert (batch.labels[1, len(ids2) :] == IGNORE).all() and (batch.ids[1, len(ids2) :] == 0).all()
    assert batch.labels[0, start - 1] == IGNORE and batch.labels[0, start] == ids[start]


def test_baselines_differ_only_in_inputs():
    two, three = _model("two_camera"), _model("three_camera")
    ctx = _context(1)
    ex = ActionExample(ctx, [5, 6])
    ids2, s2 = two.layout.action(ex)
    ids3, s3 = three.layout.action(ex)
    img = two.vocab.special("<img>")
    assert ids2.count(img) == 4 and ids3.count(img) == 6
    assert ids2[s2 - 1] == two.vocab.special("<act>") and len(ids3) - len(ids2) == 2 * 26
    assert three.config.input_cameras == ("agentview", "wrist", "ring_120")
    with pytest.raises(ViewError, match="no generated view"):
        two.action_batch([ActionExample(ctx, [5], "ring_060", None)])
    pred = two.act(ctx)
    assert pred.view is None and pred.compact is None and pred.chunk.shape == (10, 7)


def test_generation_follows_the_grammar_untrained():
    model = _model(seed=3)
    ctx = _context(2)
    view = model.predict_view(ctx, "overhead")
    pos = view.positions.tolist()
    assert len(pos) == K and pos == sorted(set(pos)) and 0 <= pos[0] and pos[-1] < 25
    assert ((view.codes >= 0) & (view.codes < CODES)).all()
    full = model.predict_view(ctx, "overhead", full=True)
    assert full.codes.shape == (25,) and full.generation.tokens[0, 25] == model.vocab.eos
    preds = model.action_distributions(ctx, list(VIEWS))
    for p in preds.values():
        assert 1 <= len(p.action_ids) <= model.config.max_action_tokens
        assert p.probs.shape == (len(p.action_ids), model.fast.vocab_size)
        assert 0.0 < p.entropy <= np.log(model.fast.vocab_size) + 1e-6
        single = model.act(ctx, p.view)  # the batched round equals one view at a time
        assert single.action_ids == p.action_ids
        assert single.entropy == pytest.approx(p.entropy, abs=1e-4)
    with pytest.raises(ViewError, match="not a candidate"):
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
