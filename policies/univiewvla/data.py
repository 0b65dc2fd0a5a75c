"""Training data: occbench datasets (collected, then ring-replayed) read into memory.

An episode is its instruction, its actions and, per camera, its frames: either decoded
from the dataset's videos (``frames="video"``: PyAV straight from LeRobot's video files,
one sequential pass per file, the episode picked out by its timestamps, far faster
than seeking frame by frame) or re-rendered from the stored simulator states
(``frames="render"``: ``occbench.replay``'s renderer, bit for bit the images the
collection and the ring replay hashed, and the images a policy encodes at score time;
a frame whose hash differs from the record is refused). The h264 videos are lossy
(``bench/frame_codes.py`` measures how many VQ codes that changes). Then, once the VQ tokenizer is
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
    roots: Sequence[str | Path],
    cameras: Sequence[str],
    progress: bool = True,
    frames: str = "video",
) -> list[Episode]:
    """Every episode of ``roots`` with the frames of ``cameras`` (each dataset must hold
    them), decoded from the videos (``frames="video"``) or re-rendered from the states
    (``"render"``)."""
    from occbench.dataset.format import episode_columns, episode_video, open_lerobot

    if frames not in ("video", "render"):
        raise UniviewVLAError(f"frames must be video or render, got {frames!r}")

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
        renderer = _Renderer(root, cameras) if frames == "render" else None
        desc = f"{'render' if renderer else 'decode'} {root.name}"
        for ep in tqdm(episodes, desc=desc, disable=not progress, leave=False):
            meta = ds.meta.episodes[ep]
            actions = episode_columns(ds, ep, ["action"])["action"].astype(np.float32)
            task = ds.meta.tasks.index[
                int(ds.hf_dataset[int(meta["dataset_from_index"])]["task_index"])
            ]
            if renderer is not None:
                images_of = renderer.episode(ds, ep)
            else:
                images_of = {c: episode_video(ds, ep, IMAGE_PREFIX + c) for c in cameras}
            for cam, images in images_of.items():
                if len(images) != len(actions):
                    raise UniviewVLAError(
                        f"{root} episode {ep}: {len(images)} {cam} frames, {len(actions)} actions"
                    )
            out.append(Episode(str(task), actions, images_of, source=f"{root}#{ep}"))
        if renderer is not None:
            renderer.close()
    if not out:
        raise UniviewVLAError(f"no episodes in {', '.join(map(str, roots))}")
    return out


class _Renderer:
    """Re-renders a dataset's episodes from their stored states, checked against the record."""

    def __init__(self, root: Path, cameras: Sequence[str]) -> None:
        from occbench.dataset import sidecar
        from occbench.replay.verify import env_for, extra_cameras

        spec = sidecar.read_spec(root)
        extra, sizes = extra_cameras(root)
        self.root = root
        self.sizes = {c: sizes.get(c, spec.image_size) for c in cameras}
        self.records = {int(r["episode_index"]): r for r in sidecar.read_episodes(root)}
        self.env = env_for(spec, extra)

    def episode(self, dataset: object, index: int) -> dict[str, np.ndarray]:
        """Camera -> ``(T, H, W, 3)`` frames of episode ``index``, as first rendered."""
        from occbench.dataset.format import episode_states
        from occbench.replay.render import RenderPlan, render_episode

        record = self.records.get(index)
        if record is None:
            raise UniviewVLAError(f"{self.root} has no occbench record of episode {index}")
        states = episode_states(dataset, index)
        rendered = render_episode(self.env, states, record, RenderPlan(dict(self.sizes)))
        if rendered.image_mismatches:
            raise UniviewVLAError(
                f"{self.root} episode {index}: {rendered.first_mismatch()}; its states do not "
                "re-render as recorded (run occbench replay --verify on it)"
            )
        return rendered.images

    def close(self) -> None:
        """Release the env."""
        self.env.close()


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


def codes_key(
    roots: Sequence[str | Path], cameras: Sequence[str], vq_digest: str, frames: str = "video"
) -> str:
    """What a codes cache is valid for: the datasets (as written), the cameras, the VQ
    weights and where the frames came from (``video`` or ``render``)."""
    import hashlib

    h = hashlib.sha256(vq_digest.encode())
    h.update(frames.encode())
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
