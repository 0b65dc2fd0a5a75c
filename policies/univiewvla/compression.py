"""Motion-Informative Token Compression (MITC): keep the K spatial tokens that changed most.

For an auxiliary view with VQ codes ``c_t`` and ``c_{t+1}`` (``grid**2`` each), the score
of spatial position ``j`` is ``delta_j = 1 - cos(E[c_t,j], E[c_{t+1},j])`` over the VQ
embedding table ``E``; a position whose code did not change scores exactly 0. The ``K``
highest-scoring positions are kept (ties go to the lower spatial index, so the choice is
deterministic) and returned **sorted by spatial index**, each with its code at ``t+1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from occbench.policies.univiewvla.errors import UniviewVLAError


@dataclass(frozen=True)
class CompactTokens:
    """The compressed form of one (or a batch of) future view(s).

    Attributes:
        codes: ``(..., K)`` VQ codes at ``t+1`` of the kept positions.
        positions: ``(..., K)`` their spatial indices (row-major in the grid), ascending.
    """

    codes: torch.Tensor
    positions: torch.Tensor

    def __post_init__(self) -> None:
        if self.codes.shape != self.positions.shape:
            raise UniviewVLAError(
                f"codes {tuple(self.codes.shape)} and positions "
                f"{tuple(self.positions.shape)} must have the same shape"
            )

    @property
    def k(self) -> int:
        """Tokens kept per view."""
        return self.codes.shape[-1]


def motion_scores(
    codes_t: torch.Tensor, codes_next: torch.Tensor, embedding: torch.Tensor
) -> torch.Tensor:
    """``delta_j = 1 - cos(E[c_t,j], E[c_{t+1},j])`` per position, shape of the codes.

    Computed in float64; positions with equal codes score exactly 0.
    """
    codes_t, codes_next = torch.as_tensor(codes_t), torch.as_tensor(codes_next)
    if codes_t.shape != codes_next.shape:
        raise UniviewVLAError(
            f"codes at t {tuple(codes_t.shape)} and t+1 {tuple(codes_next.shape)} differ in shape"
        )
    if embedding.ndim != 2:
        raise UniviewVLAError(f"embedding must be a (K, D) table, got {tuple(embedding.shape)}")
    k = embedding.shape[0]
    for name, c in (("t", codes_t), ("t+1", codes_next)):
        if c.numel() and (c.min() < 0 or c.max() >= k):
            raise UniviewVLAError(f"codes at {name} must lie in [0, {k}) for this embedding")
    table = embedding.detach().to(torch.float64)
    a, b = table[codes_t.long()], table[codes_next.long()]
    delta = 1.0 - F.cosine_similarity(a, b, dim=-1, eps=1e-12)
    return delta.masked_fill(codes_t == codes_next, 0.0)


def compress(
    codes_t: torch.Tensor, codes_next: torch.Tensor, embedding: torch.Tensor, k: int = 16
) -> CompactTokens:
    """The ``k`` most-changed positions of ``(..., N)`` code maps and their codes at ``t+1``."""
    delta = motion_scores(codes_t, codes_next, embedding)
    n = delta.shape[-1]
    if not 0 < k <= n:
        raise UniviewVLAError(f"k={k} must lie in [1, {n}] (tokens per view)")
    # a stable sort of -delta keeps equal scores in spatial order: ties -> lower index
    order = torch.argsort(-delta, dim=-1, stable=True)[..., :k]
    positions = order.sort(dim=-1).values
    codes = torch.gather(torch.as_tensor(codes_next).long(), -1, positions)
    return CompactTokens(codes=codes, positions=positions)
