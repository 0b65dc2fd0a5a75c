"""An occbench dataset (from ``collect`` or ``replay``) rewritten in another convention's layout.

``python -m occbench.libero.export SRC DST [--conventions libero] [--keep-sim-state]``

With the ``libero`` conventions the result is laid out as LeRobot's LIBERO datasets:
``observation.images.image`` (agent view) and ``observation.images.image2`` (wrist), in
their orientation (:mod:`occbench.dataset.conventions`), ``observation.state`` (the same 8
numbers) and ``action``; other cameras (ring views) keep their occbench names, oriented the
same way. ``sim_state`` (the exact simulator state) is dropped unless asked for. Images keep
their size; they are decoded and re-encoded (mp4 is lossy, so a frame moves by a few grey
levels).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np

from occbench.dataset.conventions import IMAGE_PREFIX, OCCBENCH, Conventions, get
from occbench.dataset.format import SIM_STATE_KEY
from occbench.errors import OccbenchError
from occbench.libero.errors import ExportError


def _key_map(
    features: dict[str, Any], conv: Conventions, source: Conventions = OCCBENCH
) -> dict[str, str]:
    """Source key -> exported key, for the keys that are kept."""
    out = {}
    for key in features:
        camera = source.camera_of(key)
        if camera is None and key.startswith(IMAGE_PREFIX):  # a camera it has no name for
            camera = key.removeprefix(IMAGE_PREFIX)
        if camera is not None:
            out[key] = conv.dataset_key(camera)
        elif key in ("observation.state", "action", SIM_STATE_KEY):
            out[key] = key
    return out


def _source_conventions(src: Path) -> Conventions:
    """The conventions the source dataset was written in (occbench's when it does not say)."""
    from occbench.dataset import sidecar

    try:
        return get(sidecar.read_spec(src).conventions)
    except OccbenchError:  # no occbench description: LeRobot's keys, occbench's orientation
        return OCCBENCH


def _uint8_hwc(value: Any) -> np.ndarray:
    """A LeRobot image tensor (C, H, W floats in [0, 1]) as uint8 H x W x C."""
    array = value.numpy() if hasattr(value, "numpy") else np.asarray(value)
    return np.clip(np.round(array.transpose(1, 2, 0) * 255.0), 0, 255).astype(np.uint8)


def export(
    src: str | Path,
    dst: str | Path,
    conventions: str | Conventions = "libero",
    keep_sim_state: bool = False,
    progress: bool = True,
) -> Path:
    """Write the dataset at ``src`` to ``dst`` in ``conventions``' keys and orientation."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from occbench.dataset.format import ROBOT_TYPE, open_lerobot, rgb_encoder
    from occbench.progress import tqdm

    src, dst = Path(src), Path(dst)
    conv = get(conventions)
    if dst.exists():
        raise ExportError(f"{dst} already exists; choose another destination")
    try:
        source = open_lerobot(src)
    except Exception as e:  # LeRobot raises many kinds for a folder that is not a dataset
        raise ExportError(f"{src}: not a LeRobot dataset ({type(e).__name__}: {e})") from None
    before = _source_conventions(src)
    keys = _key_map(source.meta.features, conv, before)
    if not keep_sim_state:
        keys.pop(SIM_STATE_KEY, None)
    if not any(k.startswith(IMAGE_PREFIX) for k in keys):
        raise ExportError(f"{src}: no observation.images.* feature to export")
    features = {new: dict(source.meta.features[old]) for old, new in keys.items()}
    staging = dst.with_name(f".{dst.name}.exporting")
    shutil.rmtree(staging, ignore_errors=True)
    try:
        out = LeRobotDataset.create(
            f"occbench/{dst.name}", fps=source.fps, features=features, root=staging,
            robot_type=ROBOT_TYPE, use_videos=True, rgb_encoder=rgb_encoder(),
        )
        episodes = source.meta.episodes
        bar = tqdm(total=source.num_frames, desc=f"export {conv.name}", disable=not progress)
        for ep in range(source.num_episodes):
            lo = int(episodes[ep]["dataset_from_index"])
            hi = int(episodes[ep]["dataset_to_index"])
            for i in range(lo, hi):
                item = source[i]
                frame: dict[str, Any] = {"task": item["task"]}
                for old, new in keys.items():
                    if old.startswith(IMAGE_PREFIX):
                        frame[new] = conv.present(before.restore(_uint8_hwc(item[old])))
                    else:
                        frame[new] = item[old].numpy().astype(features[new]["dtype"])
                out.add_frame(frame)
                bar.update()
            out.save_episode()
        bar.close()
        out.finalize()
        staging.rename(dst)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return dst


def main(argv: list[str] | None = None) -> int:
    """``python -m occbench.libero.export SRC DST``: one line and exit 2 on bad input."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("src", type=Path, help="an occbench dataset (collect or replay output)")
    p.add_argument("dst", type=Path, help="the new dataset's folder (must not exist)")
    p.add_argument("--conventions", default="libero", help="registered conventions (libero)")
    p.add_argument(
        "--keep-sim-state", action="store_true", help="keep the exact simulator state (sim_state)"
    )
    args = p.parse_args(argv)
    try:
        export(args.src, args.dst, args.conventions, args.keep_sim_state)
    except OccbenchError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.dst}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
