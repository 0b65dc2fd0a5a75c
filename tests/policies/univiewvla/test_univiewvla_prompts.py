import pytest
import torch

from occbench.policies.univiewvla.errors import AuxViewError, UniviewVLAError
from occbench.policies.univiewvla.prompts import task_prompt, view_label, view_prompt
from occbench.policies.univiewvla.vocab import SPECIALS, Vocabulary


def test_prompts_match_the_paper_appendix():
    assert view_prompt("ring_060", "put the black bowl on the left plate") == (
        "predict 60deg view and put the black bowl on the left plate"
    )
    assert view_prompt(
        "ring_060", "open the bottom drawer of the cabinet and put the bowl in it"
    ) == ("predict 60deg view and open the bottom drawer of the cabinet and put the bowl in it")
    assert view_prompt("overhead", "turn off the stove") == (
        "predict overhead view and turn off the stove"
    )
    assert [view_label(c) for c in ("ring_030", "ring_120", "ring_216", "ring_300")] == [
        "30deg", "120deg", "216deg", "300deg"
    ]  # fmt: skip
    assert task_prompt(None, "  put the mug  on the plate ") == "put the mug on the plate"


def test_unknown_views_raise():
    for bad in ("agentview", "wrist", "ring_60", "ring_400"):
        with pytest.raises(AuxViewError, match="not an auxiliary view"):
            view_label(bad)
    with pytest.raises(AuxViewError, match="empty"):
        view_prompt("overhead", "   ")


def test_vocabulary_blocks_are_contiguous_and_invertible():
    vocab = Vocabulary.fit(["put the black bowl on the left plate"], ("ring_060", "overhead"),
                           codebook_size=256, n_positions=625, action_vocab_size=100)  # fmt: skip
    words = {"<unk>", "predict", "60deg", "overhead", "view", "and", "put", "the", "black",
             "bowl", "on", "left", "plate"}  # fmt: skip
    assert vocab.text_size == len(words)
    assert vocab.text_offset == len(SPECIALS)
    assert vocab.block("vq") == (len(SPECIALS) + 13, len(SPECIALS) + 13 + 256)
    assert vocab.size == len(SPECIALS) + 13 + 256 + 625 + 100
    ids = vocab.encode_text("predict 60deg view and put the black bowl on the left plate")
    assert len(ids) == 12 and all(vocab.text_offset <= i < vocab.vq_offset for i in ids)
    assert vocab.decode_text(ids) == "predict 60deg view and put the black bowl on the left plate"
    codes = torch.tensor([0, 5, 255])
    assert vocab.unshift(vocab.vq(codes), "vq").tolist() == [0, 5, 255]
    assert vocab.unshift(vocab.pos(torch.tensor([624])), "pos").tolist() == [624]
    assert vocab.act(torch.tensor([0])).item() == vocab.size - 100
    with pytest.raises(UniviewVLAError, match=r"VQ code out of range.*\[0, 256\)"):
        vocab.vq(torch.tensor([256]))
    restored = Vocabulary.from_dict(vocab.to_dict())
    assert restored.size == vocab.size
    assert restored.encode_text("put the black bowl") == ids[4:8]
    assert restored.encode_text("put the red bowl")[2] == vocab.text_offset  # <unk>
