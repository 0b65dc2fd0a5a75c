"""One vocabulary over special tokens, prompt words, VQ codes, spatial positions and FAST ids.

The id space is laid out in consecutive blocks::

    [specials (8)] [text words] [VQ codes (K)] [positions <pos_j> (grid**2)] [FAST ids]

Specials: ``<pad> <bos> <eos> <sep>`` (end of prompt), ``<img>`` (an input camera frame
follows), ``<view>`` (a generated auxiliary view follows), ``<act>`` (FAST action tokens
follow) and ``<full>`` (reserved). Text is a word-level tokenizer (HuggingFace
``tokenizers`` WordLevel: lower-cased, split on whitespace and punctuation) fitted on
the prompts; unknown words map to its ``<unk>``. Position tokens ``<pos_j>`` (spatial
index ``j``) are never generated: a compact view's positions are spatial input
embeddings and saliency-head outputs (``sequence``, ``saliency``). The block stays so
that saved vocabularies and the embedding shapes of saved checkpoints keep their ids.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from typing import Any

import torch
from tokenizers import Tokenizer, models, normalizers, pre_tokenizers, trainers

from occbench.policies.univiewvla.errors import TokenizerNotFitted, UniviewVLAError
from occbench.policies.univiewvla.prompts import task_prompt

SPECIALS = ("<pad>", "<bos>", "<eos>", "<sep>", "<img>", "<view>", "<act>", "<full>")
_UNK = "<unk>"


def _text_tokenizer() -> Tokenizer:
    tok = Tokenizer(models.WordLevel(unk_token=_UNK))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    return tok


class Vocabulary:
    """The single token space the transformer models; block offsets are public properties."""

    def __init__(
        self, text: Tokenizer, codebook_size: int, n_positions: int, action_vocab_size: int
    ) -> None:
        if min(codebook_size, n_positions, action_vocab_size) <= 0:
            raise UniviewVLAError("codebook, position and action block sizes must be positive")
        self._text = text
        self.codebook_size = codebook_size
        self.n_positions = n_positions
        self.action_vocab_size = action_vocab_size
        self.text_offset = len(SPECIALS)
        self.vq_offset = self.text_offset + text.get_vocab_size()
        self.pos_offset = self.vq_offset + codebook_size
        self.act_offset = self.pos_offset + n_positions
        self.size = self.act_offset + action_vocab_size

    @classmethod
    def fit(
        cls,
        instructions: Iterable[str],
        views: Sequence[str],
        codebook_size: int,
        n_positions: int,
        action_vocab_size: int,
    ) -> Vocabulary:
        """Fit the word vocabulary on every prompt the policy will see.

        Args:
            instructions: the task instructions of the dataset.
            views: auxiliary cameras (``ring_060``, ``overhead``...); each instruction is
                fitted bare and with every view prefix.
            codebook_size: VQ codebook size ``K``.
            n_positions: tokens per view (``grid ** 2``).
            action_vocab_size: the fitted FAST tokenizer's ``vocab_size``.
        """
        texts = [task_prompt(v, i) for i in instructions for v in (None, *views)]
        if not texts:
            raise TokenizerNotFitted("no instructions to fit the text vocabulary on")
        tok = _text_tokenizer()
        trainer = trainers.WordLevelTrainer(special_tokens=[_UNK], show_progress=False)
        tok.train_from_iterator(texts, trainer=trainer)
        return cls(tok, codebook_size, n_positions, action_vocab_size)

    # -- specials ---------------------------------------------------------------------

    def special(self, name: str) -> int:
        """Id of a special token such as ``"<bos>"``."""
        try:
            return SPECIALS.index(name)
        except ValueError:
            raise UniviewVLAError(f"{name!r} is not a special token; one of {SPECIALS}") from None

    @property
    def pad(self) -> int:
        """Id of ``<pad>``."""
        return 0

    @property
    def bos(self) -> int:
        """Id of ``<bos>``."""
        return 1

    @property
    def eos(self) -> int:
        """Id of ``<eos>``."""
        return 2

    # -- blocks -------------------------------------------------------------------------

    @property
    def text_size(self) -> int:
        """Words in the text block (``<unk>`` included)."""
        return self.vq_offset - self.text_offset

    def encode_text(self, text: str) -> list[int]:
        """Vocabulary ids of a prompt's words."""
        return [self.text_offset + i for i in self._text.encode(text).ids]

    def decode_text(self, ids: Sequence[int]) -> str:
        """The words of text ids, joined by spaces (lower-cased)."""
        return " ".join(self._text.id_to_token(int(i) - self.text_offset) for i in ids)

    def vq(self, codes: torch.Tensor) -> torch.Tensor:
        """Vocabulary ids of VQ codebook indices."""
        return self._shift(codes, self.vq_offset, self.codebook_size, "VQ code")

    def pos(self, positions: torch.Tensor) -> torch.Tensor:
        """Vocabulary ids ``<pos_j>`` of spatial indices ``j``."""
        return self._shift(positions, self.pos_offset, self.n_positions, "spatial position")

    def act(self, fast_ids: torch.Tensor) -> torch.Tensor:
        """Vocabulary ids of FAST token ids."""
        return self._shift(fast_ids, self.act_offset, self.action_vocab_size, "FAST id")

    def block(self, name: str) -> tuple[int, int]:
        """``(start, stop)`` ids of block ``text``, ``vq``, ``pos`` or ``act``."""
        blocks = {
            "text": (self.text_offset, self.vq_offset),
            "vq": (self.vq_offset, self.pos_offset),
            "pos": (self.pos_offset, self.act_offset),
            "act": (self.act_offset, self.size),
        }
        if name not in blocks:
            raise UniviewVLAError(f"unknown block {name!r}; one of {sorted(blocks)}")
        return blocks[name]

    def unshift(self, ids: torch.Tensor, name: str) -> torch.Tensor:
        """Indices within block ``name`` of vocabulary ids (inverse of ``vq``, ``pos``, ``act``)."""
        start, stop = self.block(name)
        ids = torch.as_tensor(ids, dtype=torch.long)
        if ids.numel() and (ids.min() < start or ids.max() >= stop):
            raise UniviewVLAError(f"ids outside the {name} block [{start}, {stop})")
        return ids - start

    # -- persistence ------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (block sizes and the word tokenizer)."""
        return {
            "specials": list(SPECIALS),
            "codebook_size": self.codebook_size,
            "n_positions": self.n_positions,
            "action_vocab_size": self.action_vocab_size,
            "text_tokenizer": json.loads(self._text.to_str()),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Vocabulary:
        """Rebuild a vocabulary from ``to_dict`` output."""
        if tuple(data.get("specials", ())) != SPECIALS:
            raise UniviewVLAError("vocabulary was saved with different special tokens")
        text = Tokenizer.from_str(json.dumps(data["text_tokenizer"]))
        return cls(text, data["codebook_size"], data["n_positions"], data["action_vocab_size"])

    def _shift(self, x: torch.Tensor, offset: int, size: int, what: str) -> torch.Tensor:
        x = torch.as_tensor(x, dtype=torch.long)
        if x.numel() and (x.min() < 0 or x.max() >= size):
            raise UniviewVLAError(f"{what} out of range: values must lie in [0, {size})")
        return x + offset
