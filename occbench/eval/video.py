"""Score videos: an episode's frames to an mp4 file."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from occbench.atomic import atomic_path
from occbench.protocol import CONTROL_HZ

FPS = CONTROL_HZ


def write_mp4(path: str | Path, frames: Sequence[np.ndarray], fps: int = FPS) -> Path:
    """Write RGB uint8 frames (all the same size) as an H.264 mp4 (PyAV), atomically."""
    import av

    path = Path(path)
    h, w = frames[0].shape[:2]
    with atomic_path(path) as tmp, av.open(str(tmp), mode="w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height = w + (w % 2), h + (h % 2)
        stream.pix_fmt = "yuv420p"
        for frame in frames:
            img = np.ascontiguousarray(frame)
            if img.shape[0] % 2 or img.shape[1] % 2:
                img = np.pad(img, ((0, img.shape[0] % 2), (0, img.shape[1] % 2), (0, 0)))
            for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path
