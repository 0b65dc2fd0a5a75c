"""Rollout videos: frames to an mp4 file."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

FPS = 20


def quiet_libav() -> None:
    """Keep FFmpeg's notes (libx264's statistics, muxer passes) off the terminal."""
    import av.logging

    av.logging.set_libav_level(av.logging.ERROR)


def write_mp4(path: str | Path, frames: Sequence[np.ndarray], fps: int = FPS) -> Path:
    """Write RGB uint8 frames (all the same size) as an H.264 mp4 (PyAV), atomically."""
    import av

    path = Path(path)
    tmp = path.with_suffix(".part.mp4")
    h, w = frames[0].shape[:2]
    with av.open(str(tmp), mode="w") as container:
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
    tmp.replace(path)
    return path
