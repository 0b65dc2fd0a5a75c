import pytest
import torch

from occbench.policies.univiewvla.errors import UniviewVLAError
from occbench.policies.univiewvla.vq import VQVAE, VQConfig

torch.set_num_threads(1)


def _images() -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    imgs = torch.zeros(4, 128, 128, 3, dtype=torch.uint8)
    for i in range(4):
        imgs[i] = torch.randint(0, 256, (3,), generator=g).to(torch.uint8)
        y, x = 20 + 10 * i, 30 * i
        imgs[i, y : y + 40, x : x + 30] = torch.randint(0, 256, (3,), generator=g).to(torch.uint8)
    return imgs


def test_shapes_and_embedding():
    torch.manual_seed(0)
    vq = VQVAE(VQConfig.tiny())
    codes = vq.encode(_images())
    assert codes.shape == (4, 625) and codes.dtype == torch.long
    assert vq.embedding.shape == (256, 32)
    out = vq.decode(codes)
    assert out.shape == (4, 128, 128, 3) and out.dtype == torch.uint8
    assert vq.encode(_images()[:, :64, :64]).shape == (4, 625)  # any size is resized


def test_tiny_vqvae_reconstruction_loss_falls():
    torch.manual_seed(0)
    vq = VQVAE(VQConfig.tiny())
    images = _images()
    opt = torch.optim.Adam(vq.parameters(), lr=3e-3)
    first = vq.loss(images)["recon"].item()
    for _ in range(40):
        terms = vq.loss(images)
        opt.zero_grad()
        terms["loss"].backward()
        opt.step()
    last = vq.loss(images)
    assert first > 0.3
    assert last["recon"].item() < 0.5 * first
    assert set(last) == {"loss", "recon", "codebook", "commitment", "perplexity"}


def test_bad_input_raises():
    vq = VQVAE(VQConfig.tiny())
    with pytest.raises(UniviewVLAError, match="uint8 RGB"):
        vq.encode(torch.zeros(1, 128, 128, 3))
    with pytest.raises(UniviewVLAError, match=r"\(B, 625\)"):
        vq.decode(torch.zeros(1, 100, dtype=torch.long))
