import math

import pytest
import torch

from occbench.policies.univiewvla.compression import compress, motion_scores
from occbench.policies.univiewvla.errors import UniviewVLAError


def _angle_table(n: int) -> torch.Tensor:
    # code i is a 2-D unit vector at angle i degrees: 1 - cos(distance) grows with |i - j|
    a = torch.arange(n, dtype=torch.float64) * math.pi / 180
    return torch.stack([a.cos(), a.sin()], dim=1)


def test_scores_are_cosine_distances_and_zero_when_unchanged():
    table = _angle_table(91)
    codes_t = torch.tensor([0, 0, 10, 5])
    codes_next = torch.tensor([0, 90, 40, 5])
    delta = motion_scores(codes_t, codes_next, table)
    expected = torch.tensor([0.0, 1.0, 1 - math.cos(math.radians(30)), 0.0], dtype=torch.float64)
    torch.testing.assert_close(delta, expected)


def test_keeps_exactly_the_k_largest_distances_sorted_by_position():
    g = torch.Generator().manual_seed(0)
    table = _angle_table(180)
    codes_t = torch.zeros(625, dtype=torch.long)
    codes_next = torch.zeros(625, dtype=torch.long)
    moved = torch.randperm(625, generator=g)[:16]
    # sixteen positions change by distinct angles 60..135 deg; 40 distractors change by 1..40
    codes_next[moved] = torch.arange(60, 136, 5)
    distractors = torch.randperm(625, generator=g)
    distractors = distractors[~torch.isin(distractors, moved)][:40]
    codes_next[distractors] = torch.arange(1, 41)
    out = compress(codes_t, codes_next, table, k=16)
    assert out.positions.tolist() == sorted(moved.tolist())
    assert out.codes.tolist() == codes_next[out.positions].tolist()
    assert out.k == 16


def test_ties_go_to_lower_spatial_index_and_batches_work():
    table = _angle_table(10)
    codes_t = torch.zeros(2, 8, dtype=torch.long)
    codes_next = torch.tensor([[0, 5, 0, 5, 0, 5, 0, 5], [0, 0, 0, 0, 0, 0, 0, 0]])
    out = compress(codes_t, codes_next, table, k=3)
    assert out.positions.tolist() == [[1, 3, 5], [0, 1, 2]]
    assert out.codes.tolist() == [[5, 5, 5], [0, 0, 0]]


def test_bad_input_raises():
    table = _angle_table(10)
    with pytest.raises(UniviewVLAError, match="differ in shape"):
        compress(torch.zeros(4, dtype=torch.long), torch.zeros(5, dtype=torch.long), table)
    with pytest.raises(UniviewVLAError, match=r"k=9 must lie in \[1, 8\]"):
        compress(torch.zeros(8, dtype=torch.long), torch.zeros(8, dtype=torch.long), table, k=9)
    with pytest.raises(UniviewVLAError, match=r"\[0, 10\)"):
        compress(torch.zeros(8, dtype=torch.long), torch.full((8,), 10), table, k=2)
