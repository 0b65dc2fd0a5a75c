"""Which grid positions a compact view keeps: the saliency head's targets, loss and top-K.

The saliency head (``transformer.CausalTransformer.saliency``) reads the hidden state of
the last prefix token before ``<view>`` and scores every grid position. Trained against
the ``K`` positions MITC kept (``compression.compress``), its ``K`` best positions, sorted
ascending, are the positions a generated compact view's codes stand at.

The loss is listwise: a softmax over the ``grid**2`` positions against the uniform
distribution on the ``K`` kept ones, reported as the KL divergence
``KL(target || softmax(logits)) = CE - log K``, so a head that puts ``1/K`` on each kept
position scores exactly 0. Its optimum ranks every kept position above every other,
which is all top-K needs.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from occbench.policies.univiewvla.errors import UniviewVLAError


def saliency_targets(positions: torch.Tensor, n_positions: int) -> torch.Tensor:
    """``(B, n_positions)`` multi-hot float targets of ``(B, K)`` kept positions."""
    positions = torch.as_tensor(positions, dtype=torch.long)
    if positions.numel() and (positions.min() < 0 or positions.max() >= n_positions):
        raise UniviewVLAError(f"kept positions must lie in [0, {n_positions})")
    target = torch.zeros(positions.shape[0], n_positions)
    return target.scatter_(1, positions, 1.0)


def saliency_loss(logits: torch.Tensor, targets: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """Mean over the ``rows`` (``(B,)`` bool) of ``KL(uniform on targets || softmax(logits))``.

    ``logits``, ``targets``: ``(B, n_positions)``; a row's target holds ``K`` ones. Rows
    outside ``rows`` contribute 0 (and the graph still reaches every logit, as
    ``DistributedDataParallel`` needs); with no row the loss is 0.
    """
    k = targets.sum(-1).clamp(min=1)
    ce = -(targets * F.log_softmax(logits.float(), dim=-1)).sum(-1) / k
    kl = ce - torch.log(k)
    weight = rows.to(kl.dtype)
    return (kl * weight).sum() / weight.sum().clamp(min=1)


def top_positions(logits: torch.Tensor, k: int) -> torch.Tensor:
    """``(B, k)`` the ``k`` highest-scoring positions of ``(B, n)`` logits, ascending."""
    if not 0 < k <= logits.shape[-1]:
        raise UniviewVLAError(f"k={k} must lie in [1, {logits.shape[-1]}] (grid positions)")
    return logits.topk(k, dim=-1).indices.sort(dim=-1).values
