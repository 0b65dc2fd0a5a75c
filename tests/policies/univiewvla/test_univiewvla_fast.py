import json

import numpy as np
import pytest

from occbench.policies.univiewvla.errors import (
    DecodeError,
    TokenizerNotFitted,
    TokenizerRangeError,
)
from occbench.policies.univiewvla.fast import FASTConfig, FASTTokenizer, dct_matrix


def _chunks(n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 0.2, size=(n, 10, 7))
    chunks = steps.cumsum(axis=1)
    chunks[..., 6] = np.where(rng.random((n, 1)) < 0.5, -1.0, 1.0)  # gripper
    return chunks


@pytest.fixture(scope="module")
def tok() -> FASTTokenizer:
    return FASTTokenizer(FASTConfig(vocab_size=256)).fit(_chunks())


def test_dct_matrix_is_orthonormal_dct_ii():
    c = dct_matrix(10)
    np.testing.assert_allclose(c @ c.T, np.eye(10), atol=1e-12)
    x = np.arange(10.0)
    # coefficient 0 of an orthonormal DCT-II is sum / sqrt(N)
    assert (c @ x)[0] == pytest.approx(x.sum() / np.sqrt(10))


def test_round_trip_is_exact_on_quantised_coefficients(tok):
    data = _chunks().reshape(-1, 7)
    half = (data.max(axis=0) - data.min(axis=0)) / 2
    for chunk in _chunks(50, seed=0):
        ids = tok.encode(chunk)
        assert all(0 <= i < tok.vocab_size for i in ids)
        decoded = tok.decode(ids)
        assert decoded.shape == (10, 7)
        assert np.array_equal(decoded, tok.dequantize(tok.quantize(chunk)))
        # the only loss is rounding of scaled coefficients: half a step per coefficient
        # (|error| <= 0.05 per coefficient, so <= 0.05 * sqrt(T) per normalised action)
        err = np.abs(decoded - chunk) / half
        assert err.max() <= 0.5 / 10 * np.sqrt(10) + 1e-9


def test_bpe_compresses_and_flattening_is_low_frequency_first(tok):
    chunk = _chunks(1, seed=0)[0]
    q = tok.quantize(chunk)
    coeffs = dct_matrix(10) @ tok.normalize(chunk) * 10
    assert np.array_equal(q[:7], np.rint(coeffs[0]).astype(int))  # coefficient 0 of all dims
    assert np.array_equal(q[7:14], np.rint(coeffs[1]).astype(int))
    assert len(tok.encode(chunk)) < 70


def test_out_of_range_action_raises_with_dimension(tok):
    chunk = _chunks(1)[0].copy()
    chunk[3, 2] = 100.0
    with pytest.raises(TokenizerRangeError, match=r"action\[3, 2\].*outside the fitted range"):
        tok.encode(chunk)


def test_coefficient_outside_alphabet_raises():
    # fitted on smooth chunks only: an alternating chunk has a large high-frequency coefficient
    t = np.linspace(-1, 1, 10)[:, None]
    smooth = np.stack([t * a for a in np.linspace(-1, 1, 21)]).repeat(7, axis=2)
    tok = FASTTokenizer(FASTConfig(vocab_size=64)).fit(smooth)
    zigzag = np.where(np.arange(10) % 2 == 0, 1.0, -1.0)[:, None].repeat(7, axis=1)
    with pytest.raises(TokenizerRangeError, match="fitted alphabet covers"):
        tok.encode(zigzag)


def test_wrong_shape_and_unfitted_raise(tok):
    with pytest.raises(TokenizerRangeError, match=r"shape \(N, 10, 7\)"):
        tok.encode(np.zeros((5, 7)))
    with pytest.raises(TokenizerNotFitted, match="fit"):
        FASTTokenizer().encode(np.zeros((10, 7)))


def test_malformed_ids_strict_and_lenient(tok):
    ids = tok.encode(_chunks(1)[0])
    with pytest.raises(DecodeError, match="coefficients"):
        tok.decode(ids[:-1])
    lenient = tok.decode(ids[:-1], strict=False)
    assert lenient.shape == (10, 7)
    with pytest.raises(DecodeError, match="not in the FAST vocabulary"):
        tok.decode([tok.vocab_size + 5])


def test_save_load_is_json_and_identical(tok, tmp_path):
    tok.save(tmp_path)
    meta = json.loads((tmp_path / "fast.json").read_text())
    assert meta["config"]["scale"] == 10.0
    loaded = FASTTokenizer.load(tmp_path)
    assert loaded.vocab_size == tok.vocab_size
    assert loaded.coefficient_range == tok.coefficient_range
    for chunk in _chunks(20, seed=3):
        chunk = np.clip(chunk, tok._low, tok._high)
        assert loaded.encode(chunk) == tok.encode(chunk)
        assert np.array_equal(loaded.decode(tok.encode(chunk)), tok.decode(tok.encode(chunk)))
