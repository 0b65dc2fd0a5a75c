"""FAST action tokenizer: DCT-II over time, scale and round, then byte-pair encoding.

An action chunk ``(T, D)`` is normalised per dimension to ``[-1, 1]`` with a min-max
normaliser fitted on the data, transformed by the orthonormal DCT-II along time,
multiplied by ``scale`` and rounded to integers. The integers are flattened
low-frequency first (coefficient 0 of every dimension, then coefficient 1 of every
dimension, ...), shifted so the smallest fitted value is 0, mapped to one Unicode
character each, and compressed with byte-pair encoding trained (by the HuggingFace
``tokenizers`` BPE trainer) on the dataset's chunks.

Exactness: ``decode(encode(x))`` equals ``dequantize(quantize(x))`` bit for bit. BPE is
lossless over the integer coefficients, so the only loss is the rounding of the scaled
DCT coefficients; ``decode(encode(x))`` differs from ``x`` by that rounding alone.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tokenizers import Tokenizer, models, trainers

from occbench.policies.univiewvla.errors import (
    DecodeError,
    TokenizerNotFitted,
    TokenizerRangeError,
)

_FIRST_SYMBOL = 0x4E00  # a run of 20k printable, non-space characters
_META_FILE = "fast.json"
_BPE_FILE = "fast_bpe.json"


@dataclass(frozen=True)
class FASTConfig:
    """How action chunks become tokens.

    Attributes:
        horizon: time steps per chunk (``T``).
        action_dim: action dimensions (``D``; 7 = 6 end-effector deltas + gripper).
        scale: DCT coefficients are multiplied by this before rounding.
        vocab_size: target BPE vocabulary size (the fitted one can be smaller on small data).
        margin: the fitted min-max range is widened by this fraction of its width on each
            side, so actions slightly outside the training data still encode.
    """

    horizon: int = 10
    action_dim: int = 7
    scale: float = 10.0
    vocab_size: int = 1024
    margin: float = 0.0


def dct_matrix(n: int) -> np.ndarray:
    """The orthonormal DCT-II matrix ``C`` (``n x n``): coefficients ``C @ x``, inverse ``C.T``."""
    k = np.arange(n)[:, None]
    t = np.arange(n)[None, :]
    c = np.sqrt(2.0 / n) * np.cos(np.pi * (2 * t + 1) * k / (2 * n))
    c[0] /= np.sqrt(2.0)
    return c


class FASTTokenizer:
    """Fit on a dataset's action chunks; encode a chunk to BPE ids and decode ids back."""

    def __init__(self, config: FASTConfig | None = None) -> None:
        self.config = config or FASTConfig()
        self._dct = dct_matrix(self.config.horizon)
        self._low: np.ndarray | None = None
        self._high: np.ndarray | None = None
        self._qmin = 0
        self._qmax = 0
        self._bpe: Tokenizer | None = None

    # -- fitting ----------------------------------------------------------------------

    def fit(self, chunks: np.ndarray | Sequence[np.ndarray]) -> FASTTokenizer:
        """Fit the normaliser, coefficient alphabet and BPE merges on ``(N, T, D)`` chunks."""
        data = self._check_chunks(np.asarray(chunks, dtype=np.float64))
        flat = data.reshape(-1, self.config.action_dim)
        low, high = flat.min(axis=0), flat.max(axis=0)
        pad = (high - low) * self.config.margin
        self._low, self._high = low - pad, high + pad
        coeffs = np.stack([self._coefficients(self.normalize(c)) for c in data])
        self._qmin, self._qmax = int(coeffs.min()), int(coeffs.max())
        alphabet = [chr(_FIRST_SYMBOL + v) for v in range(self._qmax - self._qmin + 1)]
        bpe = Tokenizer(models.BPE())
        trainer = trainers.BpeTrainer(
            vocab_size=max(self.config.vocab_size, len(alphabet)),
            initial_alphabet=alphabet,
            limit_alphabet=len(alphabet),
            special_tokens=[],
            show_progress=False,
        )
        bpe.train_from_iterator((self._to_text(c) for c in coeffs), trainer=trainer)
        self._bpe = bpe
        return self

    @property
    def fitted(self) -> bool:
        """Whether ``fit`` or ``load`` has run."""
        return self._bpe is not None

    @property
    def vocab_size(self) -> int:
        """Number of BPE ids; ``encode`` returns ids in ``[0, vocab_size)``."""
        return self._require().get_vocab_size()

    @property
    def coefficient_range(self) -> tuple[int, int]:
        """The smallest and largest quantised coefficient the alphabet covers."""
        self._require()
        return self._qmin, self._qmax

    # -- quantisation -----------------------------------------------------------------

    def normalize(self, chunk: np.ndarray) -> np.ndarray:
        """Map a ``(T, D)`` chunk to ``[-1, 1]`` per dimension; raise if it leaves that range."""
        if self._low is None:
            self._require()
        chunk = self._check_chunks(np.asarray(chunk, dtype=np.float64)[None])[0]
        half = (self._high - self._low) / 2.0
        safe = np.where(half > 0, half, 1.0)
        norm = (chunk - (self._low + half)) / safe
        bad = np.abs(norm) > 1.0 + 1e-9
        if bad.any():
            t, d = np.argwhere(bad)[0]
            raise TokenizerRangeError(
                f"action[{t}, {d}] = {chunk[t, d]:.6g} is outside the fitted range "
                f"[{self._low[d]:.6g}, {self._high[d]:.6g}] of dimension {d} "
                "(normalised value must lie in [-1, 1]); refit on data that covers it "
                "or raise FASTConfig.margin"
            )
        return np.clip(norm, -1.0, 1.0)

    def quantize(self, chunk: np.ndarray) -> np.ndarray:
        """The flattened, low-frequency-first integer coefficients (``T * D`` ints) of a chunk."""
        q = self._coefficients(self.normalize(chunk))
        if q.min() < self._qmin or q.max() > self._qmax:
            raise TokenizerRangeError(
                f"quantised DCT coefficients span [{q.min()}, {q.max()}] but the fitted "
                f"alphabet covers [{self._qmin}, {self._qmax}]; refit the FAST tokenizer on "
                "data that includes chunks like this one"
            )
        return q

    def dequantize(self, q: np.ndarray) -> np.ndarray:
        """The ``(T, D)`` action chunk (original units) of flattened integer coefficients."""
        if self._low is None:
            self._require()
        cfg = self.config
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (cfg.horizon * cfg.action_dim,):
            raise DecodeError(
                f"expected {cfg.horizon * cfg.action_dim} coefficients, got shape {q.shape}"
            )
        coeffs = q.reshape(cfg.horizon, cfg.action_dim) / cfg.scale
        norm = self._dct.T @ coeffs
        half = (self._high - self._low) / 2.0
        return norm * half + (self._low + half)

    # -- tokens -------------------------------------------------------------------------

    def encode(self, chunk: np.ndarray) -> list[int]:
        """BPE ids of a ``(T, D)`` chunk; raises ``TokenizerRangeError`` if it is out of range."""
        ids = self._require().encode(self._to_text(self.quantize(chunk))).ids
        return list(ids)

    def decode(self, ids: Sequence[int], strict: bool = True) -> np.ndarray:
        """The ``(T, D)`` chunk of BPE ids.

        For ``ids = encode(x)`` the result equals ``dequantize(quantize(x))`` exactly.
        With ``strict=False`` (for model output) a sequence with too many coefficients is
        truncated and one with too few is padded with zero coefficients instead of raising.
        """
        bpe = self._require()
        n = self.config.horizon * self.config.action_dim
        pieces = []
        for i in ids:
            token = bpe.id_to_token(int(i))
            if token is None:
                raise DecodeError(f"id {i} is not in the FAST vocabulary of {self.vocab_size}")
            pieces.append(token)
        q = [ord(ch) - _FIRST_SYMBOL + self._qmin for ch in "".join(pieces)]
        if len(q) != n:
            if strict:
                raise DecodeError(
                    f"ids decode to {len(q)} coefficients, a ({self.config.horizon}, "
                    f"{self.config.action_dim}) chunk needs {n}; pass strict=False to pad/truncate"
                )
            q = (q + [0] * n)[:n]
        return self.dequantize(np.asarray(q))

    # -- persistence ------------------------------------------------------------------

    def save(self, folder: str | Path) -> None:
        """Write ``fast.json`` (config, normaliser, alphabet) and ``fast_bpe.json``."""
        bpe = self._require()
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        meta = {
            "config": asdict(self.config),
            "low": self._low.tolist(),
            "high": self._high.tolist(),
            "qmin": self._qmin,
            "qmax": self._qmax,
        }
        (folder / _META_FILE).write_text(json.dumps(meta, indent=2))
        bpe.save(str(folder / _BPE_FILE))

    @classmethod
    def load(cls, folder: str | Path) -> FASTTokenizer:
        """Read a tokenizer written by ``save``."""
        folder = Path(folder)
        for name in (_META_FILE, _BPE_FILE):
            if not (folder / name).is_file():
                raise TokenizerNotFitted(f"{folder / name} is missing; save a fitted tokenizer")
        meta = json.loads((folder / _META_FILE).read_text())
        tok = cls(FASTConfig(**meta["config"]))
        tok._low = np.asarray(meta["low"], dtype=np.float64)
        tok._high = np.asarray(meta["high"], dtype=np.float64)
        tok._qmin, tok._qmax = int(meta["qmin"]), int(meta["qmax"])
        tok._bpe = Tokenizer.from_file(str(folder / _BPE_FILE))
        return tok

    # -- internals --------------------------------------------------------------------

    def _require(self) -> Tokenizer:
        if self._bpe is None:
            raise TokenizerNotFitted("the FAST tokenizer is not fitted; call fit(chunks) or load()")
        return self._bpe

    def _coefficients(self, norm: np.ndarray) -> np.ndarray:
        coeffs = self._dct @ norm * self.config.scale  # (T, D), row k = frequency k
        return np.rint(coeffs).astype(np.int64).reshape(-1)

    def _to_text(self, q: np.ndarray) -> str:
        return "".join(chr(_FIRST_SYMBOL + int(v) - self._qmin) for v in q)

    def _check_chunks(self, data: np.ndarray) -> np.ndarray:
        cfg = self.config
        if data.ndim != 3 or data.shape[1:] != (cfg.horizon, cfg.action_dim):
            raise TokenizerRangeError(
                f"expected action chunks of shape (N, {cfg.horizon}, {cfg.action_dim}), "
                f"got {data.shape}"
            )
        if not np.isfinite(data).all():
            raise TokenizerRangeError("action chunks contain NaN or infinite values")
        if data.shape[0] == 0 and self._bpe is None:
            raise TokenizerRangeError("cannot fit the FAST tokenizer on zero chunks")
        return data
