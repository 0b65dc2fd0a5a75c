"""FAST action tokenizer: DCT-II over time, scale and round, then byte-pair encoding.

As published (Pertsch et al., 2025): an action chunk ``(T, D)`` is normalised per
dimension so that the 1st and 99th quantiles of the fitted data map to -1 and 1, and
clipped to ``[-1, 1]`` (``clipped_values`` counts what the clip moved); it is then
transformed by the orthonormal DCT-II along time, multiplied by ``scale`` and rounded
to integers. The integers are flattened low-frequency first (coefficient 0 of every
dimension, then coefficient 1 of every dimension, ...), shifted so the smallest
possible value is 0, mapped to one Unicode character each, and compressed with
byte-pair encoding trained (by the HuggingFace ``tokenizers`` BPE trainer) on the
dataset's chunks. The alphabet covers every coefficient a clipped chunk can have
(``|C[k] @ x| <= sum_t |C[k, t]|`` for ``x`` in ``[-1, 1]``), so every chunk encodes.

Decoding maps the coefficients back and clips the normalised actions to ``[-1, 1]``
(the fitted quantile range) again; ``decode_counted`` also says how many values lay
out of range by more than rounding can explain (``1 + sum_k |C[k, t]| / (2 scale)``),
so a policy can count out-of-range decodes instead of refusing them.

Exactness: ``decode(encode(x))`` equals ``dequantize(quantize(x))`` bit for bit. BPE is
lossless over the integer coefficients, so for ``x`` inside the quantile range the
only loss is the rounding of the scaled DCT coefficients.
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
        vocab_size: target BPE vocabulary size (at least the alphabet of coefficients).
        low_quantile: the quantile of each dimension's fitted values that maps to -1.
        high_quantile: the quantile that maps to 1.
    """

    horizon: int = 10
    action_dim: int = 7
    scale: float = 10.0
    vocab_size: int = 1024
    low_quantile: float = 0.01
    high_quantile: float = 0.99

    def __post_init__(self) -> None:
        if not 0.0 <= self.low_quantile < self.high_quantile <= 1.0:
            raise TokenizerRangeError(
                f"quantiles must satisfy 0 <= low < high <= 1, got {self.low_quantile} "
                f"and {self.high_quantile}"
            )
        if self.horizon < 1 or self.action_dim < 1 or self.scale <= 0:
            raise TokenizerRangeError("horizon, action_dim and scale must be positive")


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
        # every coefficient of a chunk in [-1, 1]: |C[k] @ x| <= sum_t |C[k, t]|
        bound = int(np.ceil(np.abs(self._dct).sum(axis=1).max() * self.config.scale))
        self._qmin, self._qmax = -bound, bound
        # the most that rounding moves one decoded normalised value of an in-range chunk
        self._rounding = float(np.abs(self._dct).sum(axis=0).max() * 0.5 / self.config.scale)
        self._fit_clipped = 0.0
        self._bpe: Tokenizer | None = None

    # -- fitting ----------------------------------------------------------------------

    def fit(self, chunks: np.ndarray | Sequence[np.ndarray]) -> FASTTokenizer:
        """Fit the quantile normaliser and the BPE merges on ``(N, T, D)`` chunks."""
        cfg = self.config
        data = self._check_chunks(np.asarray(chunks, dtype=np.float64))
        flat = data.reshape(-1, cfg.action_dim)
        self._low = np.quantile(flat, cfg.low_quantile, axis=0)
        self._high = np.quantile(flat, cfg.high_quantile, axis=0)
        self._fit_clipped = self.clipped_values(data) / data.size
        coeffs = np.stack([self._coefficients(self.normalize(c)) for c in data])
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

    @property
    def fit_clipped(self) -> float:
        """The share of the fitted action values outside the quantile range (clipped)."""
        self._require()
        return self._fit_clipped

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per dimension, the action values mapped to -1 and 1 (the fitted quantiles)."""
        self._require()
        assert self._low is not None and self._high is not None
        return self._low.copy(), self._high.copy()

    # -- quantisation -----------------------------------------------------------------

    def _unclipped(self, chunks: np.ndarray) -> np.ndarray:
        """``(..., T, D)`` chunks mapped by the quantile normaliser, before the clip."""
        if self._low is None or self._high is None:
            self._require()
        assert self._low is not None and self._high is not None
        half = (self._high - self._low) / 2.0
        safe = np.where(half > 0, half, 1.0)  # a constant dimension maps to 0
        return (chunks - (self._low + half)) / safe

    def normalize(self, chunk: np.ndarray) -> np.ndarray:
        """Map a ``(T, D)`` chunk to ``[-1, 1]`` per dimension (quantiles to -1 and 1, clipped)."""
        chunk = self._check_chunks(np.asarray(chunk, dtype=np.float64)[None])[0]
        return np.clip(self._unclipped(chunk), -1.0, 1.0)

    def clipped_values(self, chunks: np.ndarray) -> int:
        """How many values of ``(T, D)`` or ``(N, T, D)`` chunks the normaliser's clip moves."""
        data = np.asarray(chunks, dtype=np.float64)
        data = self._check_chunks(data[None] if data.ndim == 2 else data)
        return int((np.abs(self._unclipped(data)) > 1.0).sum())

    def quantize(self, chunk: np.ndarray) -> np.ndarray:
        """The flattened, low-frequency-first integer coefficients (``T * D`` ints) of a chunk."""
        return self._coefficients(self.normalize(chunk))

    def dequantize(self, q: np.ndarray) -> np.ndarray:
        """The ``(T, D)`` action chunk (original units) of flattened integer coefficients,
        clipped to the fitted quantile range."""
        return self._dequantize(q)[0]

    def _dequantize(self, q: np.ndarray) -> tuple[np.ndarray, int]:
        if self._low is None or self._high is None:
            self._require()
        assert self._low is not None and self._high is not None
        cfg = self.config
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (cfg.horizon * cfg.action_dim,):
            raise DecodeError(
                f"expected {cfg.horizon * cfg.action_dim} coefficients, got shape {q.shape}"
            )
        coeffs = q.reshape(cfg.horizon, cfg.action_dim) / cfg.scale
        norm = self._dct.T @ coeffs
        outside = int((np.abs(norm) > 1.0 + self._rounding).sum())
        half = (self._high - self._low) / 2.0
        return np.clip(norm, -1.0, 1.0) * half + (self._low + half), outside

    # -- tokens -------------------------------------------------------------------------

    def encode(self, chunk: np.ndarray) -> list[int]:
        """BPE ids of a ``(T, D)`` chunk (values outside the quantile range are clipped)."""
        ids = self._require().encode(self._to_text(self.quantize(chunk))).ids
        return list(ids)

    def decode(self, ids: Sequence[int], strict: bool = True) -> np.ndarray:
        """The ``(T, D)`` chunk of BPE ids.

        For ``ids = encode(x)`` the result equals ``dequantize(quantize(x))`` exactly.
        With ``strict=False`` (for model output) a sequence with too many coefficients is
        truncated and one with too few is padded with zero coefficients instead of raising.
        """
        return self.decode_counted(ids, strict)[0]

    def decode_counted(self, ids: Sequence[int], strict: bool = False) -> tuple[np.ndarray, int]:
        """``decode``, and how many of the chunk's values fell outside the quantile range by
        more than rounding explains (a model's decode is clipped and counted, never refused)."""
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
        return self._dequantize(np.asarray(q))

    # -- persistence ------------------------------------------------------------------

    def save(self, folder: str | Path) -> None:
        """Write ``fast.json`` (config, quantile normaliser, alphabet) and ``fast_bpe.json``."""
        bpe = self._require()
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        meta = {
            "config": asdict(self.config),
            "low": self._low.tolist(),
            "high": self._high.tolist(),
            "qmin": self._qmin,
            "qmax": self._qmax,
            "normaliser": "quantile",
            "fit_clipped": self._fit_clipped,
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
        if meta.get("normaliser") != "quantile":
            raise TokenizerNotFitted(
                f"{folder / _META_FILE} was fitted with the min-max normaliser; this code "
                "maps the 1st and 99th quantiles to [-1, 1]: train --stage tokenizer again"
            )
        tok = cls(FASTConfig(**meta["config"]))
        tok._low = np.asarray(meta["low"], dtype=np.float64)
        tok._high = np.asarray(meta["high"], dtype=np.float64)
        if (int(meta["qmin"]), int(meta["qmax"])) != (tok._qmin, tok._qmax):
            raise TokenizerNotFitted(f"{folder / _META_FILE}: its alphabet does not fit its config")
        tok._fit_clipped = float(meta["fit_clipped"])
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
