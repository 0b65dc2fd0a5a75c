"""Save and load a UniviewVLA model (and optionally its VQ-VAE) without pickle.

A checkpoint folder holds::

    config.json          model config (and VQ config), format version
    vocab.json           the vocabulary (block sizes, word tokenizer)
    fast/                the FAST tokenizer (fast.json, fast_bpe.json)
    model.safetensors    transformer weights
    vq.safetensors       VQ-VAE weights (when saved with one)

Tensors go through ``safetensors``; everything else is JSON. Loading never unpickles.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from occbench.policies.univiewvla.errors import CheckpointError
from occbench.policies.univiewvla.fast import FASTTokenizer
from occbench.policies.univiewvla.model import UniviewVLA, UniviewVLAConfig
from occbench.policies.univiewvla.vocab import Vocabulary
from occbench.policies.univiewvla.vq import VQVAE, VQConfig

FORMAT = 3
"""Format 3: the FAST normaliser maps the 1st and 99th quantiles to [-1, 1] and the model
config keeps the world model's interval ``t -> t+k``. Format 2 (min-max FAST, MITC and
the world model one control step ahead) and format 1 (prompt before the image context)
are refused: their tokens and weights mean something else under this code."""
_SPATIAL = {"spatial.weight", "saliency.weight", "saliency.bias"}


@dataclass(frozen=True)
class Checkpoint:
    """What ``load_checkpoint`` returns.

    Attributes:
        model: the UniviewVLA model (in eval mode), with its vocabulary and FAST tokenizer.
        vq: the VQ-VAE saved alongside, or ``None``.
    """

    model: UniviewVLA
    vq: VQVAE | None


def save_checkpoint(folder: str | Path, model: UniviewVLA, vq: VQVAE | None = None) -> Path:
    """Write ``model`` (and ``vq``) to ``folder``; returns the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    config = {
        "format": FORMAT,
        "model": model.config.to_dict(),
        "vq": asdict(vq.config) if vq is not None else None,
    }
    (folder / "config.json").write_text(json.dumps(config, indent=2))
    (folder / "vocab.json").write_text(json.dumps(model.vocab.to_dict()))
    model.fast.save(folder / "fast")
    save_file(_contiguous(model.transformer.state_dict()), str(folder / "model.safetensors"))
    if vq is not None:
        save_file(_contiguous(vq.state_dict()), str(folder / "vq.safetensors"))
    return folder


def load_checkpoint(folder: str | Path, device: str = "cpu") -> Checkpoint:
    """Read a folder written by ``save_checkpoint``; the models come back in eval mode."""
    folder = Path(folder)
    for name in ("config.json", "vocab.json", "model.safetensors"):
        if not (folder / name).is_file():
            raise CheckpointError(
                f"{folder / name} is missing; is {folder} a UniviewVLA checkpoint?"
            )
    config = json.loads((folder / "config.json").read_text())
    if config.get("format") == 1:
        raise CheckpointError(
            f"{folder} is a format-1 checkpoint, trained with the prompt before the image "
            f"context; this code reads format {FORMAT} (image context first, then the "
            "prompt) and the old weights would give garbage: retrain its world and action "
            "stages (occbench train --stage world, then --stage action)"
        )
    if config.get("format") == 2:
        raise CheckpointError(
            f"{folder} is a format-2 checkpoint: its FAST tokenizer is min-max normalised and "
            f"its world model predicts one control step ahead; this code reads format {FORMAT} "
            "(1st-99th quantile FAST, the interval t -> t+k kept in the config): retrain from "
            "the tokenizer (occbench train --stage tokenizer, then world, then action)"
        )
    if config.get("format") != FORMAT:
        raise CheckpointError(
            f"{folder / 'config.json'} has format {config.get('format')!r}; "
            f"this code reads format {FORMAT}"
        )
    vocab = Vocabulary.from_dict(json.loads((folder / "vocab.json").read_text()))
    fast = FASTTokenizer.load(folder / "fast")
    model = UniviewVLA(UniviewVLAConfig.from_dict(config["model"]), vocab, fast)
    _load_into(model.transformer, folder / "model.safetensors", device)
    vq = None
    if config.get("vq") is not None:
        vq = VQVAE(VQConfig(**config["vq"]))
        _load_into(vq, folder / "vq.safetensors", device)
        vq.eval()
    return Checkpoint(model=model.to(device).eval(), vq=vq)


def _contiguous(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().contiguous().cpu() for k, v in state.items()}


def _load_into(module: torch.nn.Module, path: Path, device: str) -> None:
    if not path.is_file():
        raise CheckpointError(f"{path} is missing; the checkpoint config says it should exist")
    try:
        state = load_file(str(path), device=device)
    except (OSError, SafetensorError) as exc:
        raise CheckpointError(f"{path} is not a readable safetensors file: {exc}") from exc
    missing, unexpected = module.load_state_dict(state, strict=False)
    if missing and not unexpected and set(missing) <= _SPATIAL:
        raise CheckpointError(
            f"{path} has no spatial embedding or saliency head: it was saved before compact "
            "views took their positions from the saliency head; train its world and action "
            "stages again"
        )
    if missing or unexpected:
        raise CheckpointError(
            f"{path} does not match the config: missing {sorted(missing)[:5]}, "
            f"unexpected {sorted(unexpected)[:5]}"
        )
    module.to(device)
