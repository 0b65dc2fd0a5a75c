"""Saving a kept episode off the control loop, with progress; a failed save keeps the frames.

``save_kept`` runs ``DemoDataset.save`` in a worker thread and waits for it, telling
the live view how far the video encoding is (``saving episode 3: 1200/9000 frames
encoded``) so the page and the terminal show it; Ctrl-C is held until the save is
done, as before. When the save fails (LeRobot's encoder, a full disk), the dataset
is rolled back by its journal, the episode's frames are written to
``DATASET_DIR/raw/unsaved/`` (an ``.npz``, ``load_unsaved`` reads it back), and the
note says where: the session goes on, nothing is lost and no traceback is shown.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from occbench.collect.recorder import EpisodeStart, RecordedEpisode
from occbench.dataset.format import DemoDataset, held_interrupts

UNSAVED = Path("raw") / "unsaved"


@dataclass(frozen=True)
class Saved:
    """What became of a kept episode.

    Attributes:
        index: its episode index in the dataset (None: the save failed).
        note: the sentence shown: ``kept (episode N, K frames)`` or why not and where it is.
        unsaved: where the frames of a failed save were written.
    """

    index: int | None
    note: str
    unsaved: Path | None = None


def write_unsaved(ep: RecordedEpisode, folder: Path, device: str = "") -> Path:
    """Write an episode's frames and outcome to a new ``.npz`` in ``folder``; its path."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    arrays: dict[str, Any] = {f"images.{c}": v for c, v in ep.images.items()}
    meta = {
        "init_index": ep.start.init_index,
        "seed": ep.start.seed,
        "outcome": ep.outcome,
        "success": ep.success,
        "subgoals": ep.subgoals,
        "device": device,
    }
    for target in (Path(folder), Path(tempfile.gettempdir()) / "occbench-unsaved"):
        try:
            target.mkdir(parents=True, exist_ok=True)
            path = target / f"episode-{stamp}-{len(ep)}frames.npz"
            n = 1
            while path.exists():
                n += 1
                path = target / f"episode-{stamp}-{len(ep)}frames-{n}.npz"
            partial = path.with_suffix(".npz.partial")
            with open(partial, "wb") as f:
                np.savez(
                    f,
                    state=ep.state,
                    sim_state=ep.sim_state,
                    action=ep.action,
                    frame_success=ep.frame_success,
                    final_state=ep.final_state,
                    meta=np.array(json.dumps(meta)),
                    **arrays,
                )
            partial.rename(path)
            return path
        except OSError:
            continue
    raise OSError(f"could not write the unsaved episode to {folder} nor to the temp folder")


def load_unsaved(path: str | Path) -> RecordedEpisode:
    """An episode written by ``write_unsaved``, ready for ``DemoDataset.save``."""
    with np.load(path) as f:
        meta = json.loads(str(f["meta"]))
        images = {k.split(".", 1)[1]: f[k] for k in f.files if k.startswith("images.")}
        return RecordedEpisode(
            start=EpisodeStart(init_index=meta["init_index"], seed=meta["seed"]),
            outcome=meta["outcome"],
            images=images,
            state=f["state"],
            sim_state=f["sim_state"],
            action=f["action"],
            frame_success=f["frame_success"],
            final_state=f["final_state"],
            success=bool(meta["success"]),
            subgoals=dict(meta["subgoals"]),
            step_ms=np.zeros(len(f["action"])),
        )


class _Progress:
    def __init__(self) -> None:
        self.done, self.total = 0, 0

    def __call__(self, done: int, total: int) -> None:
        self.done, self.total = done, total


def save_kept(
    dataset: DemoDataset,
    ep: RecordedEpisode,
    device: str,
    status: Any,
    poll_s: float = 0.25,
) -> Saved:
    """Save ``ep`` in a worker thread, showing progress through ``status(text)``; never raises
    for a failed save (the note says what failed and where the frames are)."""
    index = dataset.num_episodes
    progress = _Progress()
    result: dict[str, Any] = {}

    def work() -> None:
        try:
            result["index"] = dataset.save(ep, device, progress=progress)
        except Exception as exc:  # noqa: BLE001  (reported below, with where the frames are)
            result["error"] = exc

    worker = threading.Thread(target=work, name="occbench-save", daemon=True)
    status(f"saving episode {index}: {len(ep)} frames...")
    shown = -1
    with held_interrupts():  # Ctrl-C waits for the save, as a save on this thread did
        worker.start()
        while worker.is_alive():
            worker.join(poll_s)
            if progress.done != shown and worker.is_alive():
                shown = progress.done
                status(f"saving episode {index}... {progress.done}/{len(ep)} frames encoded")
    if "error" not in result:
        return Saved(result["index"], f"kept (episode {result['index']}, {len(ep)} frames)")
    exc = result["error"]
    reason = " ".join(str(exc).split()) or type(exc).__name__
    try:
        where = write_unsaved(ep, dataset.root / UNSAVED, device)
    except OSError as dump_exc:
        return Saved(None, f"save FAILED ({reason}); the episode is lost: {dump_exc}")
    return Saved(
        None,
        f"save FAILED ({reason}); the dataset is unchanged and the episode's "
        f"{len(ep)} frames are kept in {where}",
        where,
    )


def resave(dataset_dir: str | Path, path: str | Path) -> int:
    """Save an episode written by ``write_unsaved`` into the dataset it was kept for.

    Its episode index; the ``.npz`` is removed once the episode is in the dataset.
    """
    from occbench.dataset import sidecar

    root = Path(dataset_dir)
    spec = sidecar.read_spec(root)
    xml = (root / sidecar.SIDECAR / f"model_{spec.model_hash}.xml").read_text()
    ep = load_unsaved(path)
    with np.load(path) as f:
        device = json.loads(str(f["meta"])).get("device", "")
    index = DemoDataset.resume(root, spec, xml).save(ep, device)
    Path(path).unlink()
    return index
