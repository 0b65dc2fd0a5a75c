"""An image VQ-VAE of our own: one RGB view to a ``grid x grid`` map of codebook indices.

Images (uint8, ``(B, H, W, 3)``, any size; occbench renders 128x128) are resized
bilinearly to ``4 * grid`` pixels square (100x100 for the paper's 25x25 grid), encoded
by two stride-2 convolutions (x4 downsampling) and residual blocks, and snapped to the
nearest codebook vector. Training uses the plain VQ-VAE objective: reconstruction MSE +
codebook loss + ``beta`` x commitment loss, with the straight-through estimator carrying
decoder gradients to the encoder. ``decode`` mirrors the encoder and resizes back to
``image_size``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from occbench.policies.univiewvla.errors import UniviewVLAError


@dataclass(frozen=True)
class VQConfig:
    """Shape and size of the VQ-VAE.

    Attributes:
        image_size: side of the images ``decode`` returns (and ``encode`` expects, though
            any size is resized).
        grid: side of the token grid; ``grid ** 2`` tokens per view (25 -> 625).
        codebook_size: number of codebook vectors ``K``.
        code_dim: dimension ``D`` of each codebook vector.
        channels: convolution width at full resolution (doubled after downsampling).
        res_blocks: residual blocks at the token resolution, in encoder and decoder each.
        beta: weight of the commitment loss.
    """

    image_size: int = 128
    grid: int = 25
    codebook_size: int = 1024
    code_dim: int = 64
    channels: int = 64
    res_blocks: int = 2
    beta: float = 0.25

    @classmethod
    def tiny(cls, **overrides: Any) -> VQConfig:
        """Trains in seconds on a CPU: 256 x 32 codebook, 16 channels, one residual block."""
        return replace(cls(codebook_size=256, code_dim=32, channels=16, res_blocks=1), **overrides)

    @classmethod
    def base(cls, **overrides: Any) -> VQConfig:
        """The default size: 1024 x 64 codebook, 64 channels, two residual blocks."""
        return replace(cls(), **overrides)

    @property
    def tokens(self) -> int:
        """Tokens per view (``grid ** 2``)."""
        return self.grid * self.grid


class _Residual(nn.Module):
    def __init__(self, ch: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.GroupNorm(8, ch), nn.SiLU(), nn.Conv2d(ch, ch, 3, padding=1),
            nn.GroupNorm(8, ch), nn.SiLU(), nn.Conv2d(ch, ch, 3, padding=1),
        )  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class VQVAE(nn.Module):
    """Encode views to codebook indices, decode indices to views, and the training loss."""

    def __init__(self, config: VQConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config or VQConfig()
        ch, wide = cfg.channels, 2 * cfg.channels
        self.encoder = nn.Sequential(
            nn.Conv2d(3, ch, 3, padding=1), nn.SiLU(),
            nn.Conv2d(ch, ch, 4, stride=2, padding=1), nn.SiLU(),
            nn.Conv2d(ch, wide, 4, stride=2, padding=1),
            *[_Residual(wide) for _ in range(cfg.res_blocks)],
            nn.GroupNorm(8, wide), nn.SiLU(), nn.Conv2d(wide, cfg.code_dim, 1),
        )  # fmt: skip
        self.decoder = nn.Sequential(
            nn.Conv2d(cfg.code_dim, wide, 3, padding=1),
            *[_Residual(wide) for _ in range(cfg.res_blocks)],
            nn.GroupNorm(8, wide), nn.SiLU(),
            nn.ConvTranspose2d(wide, ch, 4, stride=2, padding=1), nn.SiLU(),
            nn.ConvTranspose2d(ch, ch, 4, stride=2, padding=1), nn.SiLU(),
            nn.Conv2d(ch, 3, 3, padding=1),
        )  # fmt: skip
        self.codebook = nn.Embedding(cfg.codebook_size, cfg.code_dim)
        nn.init.uniform_(self.codebook.weight, -1.0 / cfg.codebook_size, 1.0 / cfg.codebook_size)

    @property
    def embedding(self) -> torch.Tensor:
        """The codebook table ``E`` as a ``(K, D)`` tensor (what MITC measures distances in)."""
        return self.codebook.weight

    # -- public API -------------------------------------------------------------------

    @torch.no_grad()
    def encode(self, images: torch.Tensor) -> torch.Tensor:
        """Codebook indices ``(B, grid**2)`` (row-major) of uint8 images ``(B, H, W, 3)``."""
        codes, _ = self._quantize(self._encode(self._prepare(images)))
        return codes

    @torch.no_grad()
    def decode(self, codes: torch.Tensor) -> torch.Tensor:
        """Uint8 images ``(B, image_size, image_size, 3)`` of indices ``(B, grid**2)``."""
        x = self._decode(self._lookup(codes))
        x = F.interpolate(x, size=self.config.image_size, mode="bilinear", align_corners=False)
        return ((x.clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8).permute(0, 2, 3, 1)

    def loss(self, images: torch.Tensor) -> dict[str, torch.Tensor]:
        """Training terms on uint8 images: ``loss`` (their weighted sum), ``recon``, ``codebook``,
        ``commitment`` and ``perplexity`` (codebook usage, for monitoring)."""
        x = self._prepare(images)
        z = self._encode(x)
        codes, q = self._quantize(z)
        codebook = F.mse_loss(q, z.detach())
        commitment = F.mse_loss(z, q.detach())
        q_st = z + (q - z).detach()  # straight-through estimator
        recon = F.mse_loss(self._decode(q_st), x)
        counts = torch.bincount(codes.reshape(-1), minlength=self.config.codebook_size).float()
        p = counts / counts.sum()
        perplexity = torch.exp(-(torch.special.xlogy(p, p)).sum())
        total = recon + codebook + self.config.beta * commitment
        return {
            "loss": total,
            "recon": recon.detach(),
            "codebook": codebook.detach(),
            "commitment": commitment.detach(),
            "perplexity": perplexity.detach(),
        }

    # -- internals --------------------------------------------------------------------

    def _prepare(self, images: torch.Tensor) -> torch.Tensor:
        if not isinstance(images, torch.Tensor):
            images = torch.as_tensor(images)
        if images.dtype != torch.uint8 or images.ndim != 4 or images.shape[-1] != 3:
            raise UniviewVLAError(
                f"VQVAE expects uint8 RGB images of shape (B, H, W, 3), got "
                f"{images.dtype} {tuple(images.shape)}"
            )
        x = images.permute(0, 3, 1, 2).float().div(127.5).sub(1.0)
        x = x.to(self.codebook.weight.device)
        side = 4 * self.config.grid
        return F.interpolate(x, size=side, mode="bilinear", align_corners=False, antialias=True)

    def _encode(self, x: torch.Tensor) -> torch.Tensor:
        return self.encoder(x)  # (B, D, grid, grid)

    def _decode(self, q: torch.Tensor) -> torch.Tensor:
        return self.decoder(q)

    def _quantize(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b, d, h, w = z.shape
        flat = z.permute(0, 2, 3, 1).reshape(-1, d)
        table = self.codebook.weight
        dist = flat.pow(2).sum(1, keepdim=True) - 2 * flat @ table.T + table.pow(2).sum(1)[None]
        codes = dist.argmin(dim=1).reshape(b, h * w)
        return codes, self._lookup(codes)

    def _lookup(self, codes: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        if codes.ndim != 2 or codes.shape[1] != cfg.tokens:
            raise UniviewVLAError(
                f"expected codes of shape (B, {cfg.tokens}), got {tuple(codes.shape)}"
            )
        if codes.min() < 0 or codes.max() >= cfg.codebook_size:
            raise UniviewVLAError(f"codes must lie in [0, {cfg.codebook_size})")
        q = self.codebook(codes.to(self.codebook.weight.device))
        return q.reshape(codes.shape[0], cfg.grid, cfg.grid, cfg.code_dim).permute(0, 3, 1, 2)
