"""Training data: occbench datasets (collected, then ring-replayed) read into memory.

An episode is its instruction, its actions and, per camera, its frames decoded from
the dataset's videos. Frames are decoded with PyAV straight from LeRobot's video
files (one sequential pass per file, the episode picked out by its timestamps),
which is far faster than seeking frame by frame. Then, once the VQ tokenizer is
trained, every frame becomes its ``grid**2`` codes (``encode_episodes``) and the
stages sample examples from codes only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from occbench.policies.univiewvla.errors import UniviewVLAError
from occbench.progress import tqdm

IMAGE_PREFIX = "observation.images."


@dataclass
class Episode:
    """One demonstration in memory.

    Attributes:
        instruction: the task's language instruction.
        actions: ``(T, 7)`` float32 actions.
        frames: camera -> ``(T, H, W, 3)`` uint8 images.
        codes: camera -> ``(T, grid**2)`` VQ codes (after ``encode_episodes``).
        source: ``DATASET_DIR#episode`` it came from.
    """

    instruction: str
    actions: np.ndarray
    frames: dict[str, np.ndarray]
    codes: dict[str, torch.Tensor] = field(default_factory=dict)
    source: str = ""

    def __len__(self) -> int:
        return len(self.actions)


def dataset_cameras(root: Path) -> tuple[str, ...]:
    """The cameras a dataset holds (``observation.images.<camera>`` features)."""
    import json

    info = json.loads((Path(root) / "meta" / "info.json").read_text())
    return tuple(k[len(IMAGE_PREFIX) :] for k in info["features"] if k.startswith(IMAGE_PREFIX))


def load_episodes(
    roots: Sequence[str | Path], cameras: Sequence[str], progress: bool = True
) -> list[Episode]:
    """Every episode of ``roots`` with the frames of ``cameras`` (each dataset must hold them)."""
    from occbench.collect.dataset import episode_columns, episode_video, open_lerobot

    out: list[Episode] = []
    for root in roots:
        root = Path(root)
        have = dataset_cameras(root)
        missing = [c for c in cameras if c not in have]
        if missing:
            raise UniviewVLAError(
                f"{root} has no cameras {missing} (it has {list(have)}); "
                "run `occbench replay` on it to add the ring"
            )
        ds = open_lerobot(root)
        episodes = range(int(ds.meta.total_episodes))
        for ep in tqdm(episodes, desc=f"decode {root.name}", disable=not progress, leave=False):
            meta = ds.meta.episodes[ep]
            actions = episode_columns(ds, ep, ["action"])["action"].astype(np.float32)
            task = ds.meta.tasks.index[
                int(ds.hf_dataset[int(meta["dataset_from_index"])]["task_index"])
            ]
            frames = {}
            for cam in cameras:
                images = episode_video(ds, ep, IMAGE_PREFIX + cam)
                if len(images) != len(actions):
                    raise UniviewVLAError(
                        f"{root} episode {ep}: {len(images)} {cam} frames decoded, "
                        f"{len(actions)} actions"
                    )
                frames[cam] = images
            out.append(Episode(str(task), actions, frames, source=f"{root}#{ep}"))
    if not out:
        raise UniviewVLAError(f"no episodes in {', '.join(map(str, roots))}")
    return out


@torch.inference_mode()
def encode_episodes(
    episodes: Sequence[Episode], vq: torch.nn.Module, batch: int = 64, progress: bool = True
) -> None:
    """Fill each episode's ``codes`` with the VQ codes of every frame of every camera."""
    device = next(vq.parameters()).device
    total = sum(len(e) * len(e.frames) for e in episodes)
    with tqdm(total=total, desc="vq encode", unit="frame", disable=not progress) as bar:
        for ep in episodes:
            for cam, frames in ep.frames.items():
                parts = []
                for i in range(0, len(frames), batch):
                    images = torch.from_numpy(frames[i : i + batch]).to(device)
                    parts.append(vq.encode(images).cpu())
                    bar.update(len(images))
                ep.codes[cam] = torch.cat(parts)


def action_chunk(actions: np.ndarray, t: int, horizon: int) -> np.ndarray:
    """The ``horizon`` actions from ``t``; past the episode's end the last action repeats."""
    idx = np.minimum(np.arange(t, t + horizon), len(actions) - 1)
    return actions[idx]


def all_chunks(episodes: Sequence[Episode], horizon: int) -> np.ndarray:
    """Every chunk of every episode, ``(N, horizon, 7)`` (what FAST is fitted on)."""
    return np.stack([action_chunk(e.actions, t, horizon) for e in episodes for t in range(len(e))])


def codes_key(roots: Sequence[str | Path], cameras: Sequence[str], vq_digest: str) -> str:
    """What a codes cache is valid for: the datasets (as written), the cameras, the VQ weights."""
    import hashlib

    h = hashlib.sha256(vq_digest.encode())
    for root in roots:
        root = Path(root).resolve()
        h.update(str(root).encode())
        h.update((root / "meta" / "info.json").read_bytes())
    h.update(",".join(cameras).encode())
    return h.hexdigest()[:16]


def save_codes(episodes: Sequence[Episode], path: Path) -> Path:
    """Every episode's codes and actions (safetensors) and its instruction (JSON), atomically."""
    import json

    from safetensors.torch import save_file

    from occbench.atomic import atomic_path, write_atomic

    tensors: dict[str, torch.Tensor] = {}
    meta = []
    for i, ep in enumerate(episodes):
        tensors[f"{i}/actions"] = torch.from_numpy(np.ascontiguousarray(ep.actions))
        for cam, codes in ep.codes.items():
            tensors[f"{i}/codes/{cam}"] = codes.contiguous()
        meta.append({"instruction": ep.instruction, "source": ep.source, "cameras": list(ep.codes)})
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp))
    write_atomic(path.with_suffix(".json"), json.dumps(meta))
    return path


def load_codes(path: Path) -> list[Episode]:
    """Episodes back from ``save_codes`` (codes and actions; no frames)."""
    import json

    from safetensors.torch import load_file

    meta = json.loads(path.with_suffix(".json").read_text())
    tensors = load_file(str(path))
    out = []
    for i, m in enumerate(meta):
        codes = {c: tensors[f"{i}/codes/{c}"] for c in m["cameras"]}
        actions = tensors[f"{i}/actions"].numpy()
        out.append(Episode(m["instruction"], actions, {}, codes, m["source"]))
    return out
