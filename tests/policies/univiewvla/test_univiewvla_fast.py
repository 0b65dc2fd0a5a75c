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
    low, high = tok.bounds
    half = (high - low) / 2
    for chunk in _chunks(50, seed=0):
        chunk = np.clip(chunk, low, high)  # inside the quantile range: rounding is the only loss
        ids = tok.encode(chunk)
        assert all(0 <= i < tok.vocab_size for i in ids)
        decoded = tok.decode(ids)
        assert decoded.shape == (10, 7)
        assert np.array_equal(decoded, tok.dequantize(tok.quantize(chunk)))
        # half a step per coefficient (|error| <= 0.05), so <= 0.05 * sqrt(T) per action
        err = np.abs(decoded - chunk) / half
        assert err.max() <= 0.5 / 10 * np.sqrt(10) + 1e-9


def test_the_1st_and_99th_quantiles_map_to_minus_one_and_one():
    # each dimension's 1010 fitted values are 0, 1, ..., 1009 (dimension d shifted by d)
    values = np.arange(1010.0).reshape(101, 10, 1) + np.arange(7.0)
    tok = FASTTokenizer(FASTConfig(vocab_size=128)).fit(values)
    low, high = tok.bounds
    # numpy's linear quantile: index q * (n - 1) = 10.09 and 998.91
    np.testing.assert_allclose(low, 10.09 + np.arange(7.0))
    np.testing.assert_allclose(high, 998.91 + np.arange(7.0))
    assert tok.fit_clipped == pytest.approx(22 / 1010)  # 0..10 and 999..1009 lie outside
    chunk = np.full((10, 7), 504.5) + np.arange(7.0)
    chunk[0] = low
    chunk[1] = high
    norm = tok.normalize(chunk)
    np.testing.assert_allclose(norm[0], -1.0)
    np.testing.assert_allclose(norm[1], 1.0)
    np.testing.assert_allclose(norm[2:], 0.0, atol=1e-12)


def test_out_of_range_chunks_are_clipped_and_counted_not_refused(tok):
    low, high = tok.bounds
    chunk = np.clip(_chunks(1)[0], low, high)
    wild = chunk.copy()
    wild[3, 2] = high[2] + 100.0
    wild[4, 0] = low[0] - 5.0
    assert tok.clipped_values(chunk) == 0 and tok.clipped_values(wild) == 2
    assert tok.clipped_values(np.stack([wild, wild, chunk])) == 4
    at_bounds = chunk.copy()
    at_bounds[3, 2], at_bounds[4, 0] = high[2], low[0]
    assert tok.encode(wild) == tok.encode(at_bounds)  # the clip is the whole effect
    norm = tok.normalize(wild)
    assert norm[3, 2] == 1.0 and norm[4, 0] == -1.0


def test_every_clipped_chunk_encodes_even_unlike_the_data():
    # fitted on smooth chunks only; an alternating chunk has a large high-frequency
    # coefficient, still inside the alphabet, which covers all of [-1, 1]^T
    t = np.linspace(-1, 1, 10)[:, None]
    smooth = np.stack([t * a for a in np.linspace(-1, 1, 21)]).repeat(7, axis=2)
    tok = FASTTokenizer(FASTConfig(vocab_size=96)).fit(smooth)
    assert tok.coefficient_range == (-32, 32)  # ceil(10 * sqrt(10)): coefficient 0 of all ones
    zigzag = np.where(np.arange(10) % 2 == 0, 1.0, -1.0)[:, None].repeat(7, axis=1)
    ids = tok.encode(zigzag)
    assert np.array_equal(tok.decode(ids), tok.dequantize(tok.quantize(zigzag)))
    np.testing.assert_allclose(tok.decode(ids), zigzag, atol=0.05 * np.sqrt(10))


def test_an_out_of_range_decode_is_clipped_and_counted(tok):
    low, high = tok.bounds
    q = np.zeros(70, dtype=int)
    q[0], q[7] = 32, 30  # dimension 0 decodes to 2.34, 2.21, 1.96, 1.62, 1.22, 0.80, ...
    chunk, clipped = tok._dequantize(q)
    assert clipped == 5  # beyond 1 + the rounding bound (0.147): the first five steps
    np.testing.assert_array_equal(chunk[:5, 0], np.full(5, high[0]))
    mid = (low[0] + high[0]) / 2
    np.testing.assert_allclose(chunk[5:, 0], mid + (high[0] - mid) * np.array(
        [0.80204999, 0.40283668, 0.06324555, -0.18348184, -0.31319411]), rtol=1e-7)
    np.testing.assert_allclose(chunk[:, 1:], np.tile((low[1:] + high[1:]) / 2, (10, 1)))
    ids = tok.encode(np.clip(_chunks(1)[0], low, high))
    decoded, n = tok.decode_counted(ids)
    assert n == 0 and np.array_equal(decoded, tok.decode(ids))


def test_bpe_compresses_and_flattening_is_low_frequency_first(tok):
    chunk = _chunks(1, seed=0)[0]
    q = tok.quantize(chunk)
    coeffs = dct_matrix(10) @ tok.normalize(chunk) * 10
    assert np.array_equal(q[:7], np.rint(coeffs[0]).astype(int))  # coefficient 0 of all dims
    assert np.array_equal(q[7:14], np.rint(coeffs[1]).astype(int))
    assert len(tok.encode(chunk)) < 70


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
    assert loaded.fit_clipped == tok.fit_clipped
    for chunk in _chunks(20, seed=3):
        assert loaded.encode(chunk) == tok.encode(chunk)
        assert np.array_equal(loaded.decode(tok.encode(chunk)), tok.decode(tok.encode(chunk)))


def test_a_min_max_tokenizer_is_refused_with_what_to_do(tok, tmp_path):
    tok.save(tmp_path)
    meta = json.loads((tmp_path / "fast.json").read_text())
    del meta["normaliser"]
    (tmp_path / "fast.json").write_text(json.dumps(meta))
    with pytest.raises(TokenizerNotFitted, match="min-max normaliser.*--stage tokenizer again"):
        FASTTokenizer.load(tmp_path)


def test_bad_quantiles_are_refused():
    with pytest.raises(TokenizerRangeError, match="0 <= low < high <= 1"):
        FASTConfig(low_quantile=0.99, high_quantile=0.01)
