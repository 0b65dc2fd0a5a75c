"""Saving one episode into a LeRobot dataset all or nothing, across crashes.

LeRobot appends an episode by writing new data and video files and rewriting
``meta/info.json``, ``meta/stats.json`` and ``meta/tasks.parquet`` in place; a
crash in between leaves a dataset that does not open. Before a save, the journal
copies those three files and lists every file that exists; after the save (and
occbench's episode record) it is deleted. A journal found later means the save
never finished: ``recover`` puts the copies back and deletes the files the save
added, so the dataset is exactly what it was before that episode.

Only LeRobot's part of the folder is rolled back: ``meta/occbench/`` (occbench's
records, the journal itself) and ``raw/`` (MCAP session logs) are left alone.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from occbench.atomic import write_atomic
from occbench.dataset.sidecar import SIDECAR, episode_path

JOURNAL = SIDECAR / "journal"
REWRITTEN = ("meta/info.json", "meta/stats.json", "meta/tasks.parquet")
UNTOUCHED = (SIDECAR, Path("raw"))
STATE_FILE = "journal.json"


def _lerobot_files(root: Path) -> list[str]:
    out = []
    for path in root.rglob("*"):
        rel = path.relative_to(root)
        if any(rel.is_relative_to(u) for u in UNTOUCHED):
            continue
        if path.is_file():
            out.append(rel.as_posix())
    return sorted(out)


def begin(root: Path, episode_index: int) -> None:
    """Note what the dataset is before episode ``episode_index`` is saved."""
    journal = root / JOURNAL
    if journal.exists():
        raise RuntimeError(f"{journal} exists: recover() the dataset before saving")
    staging = journal.with_name(journal.name + ".new")
    shutil.rmtree(staging, ignore_errors=True)
    (staging / "files").mkdir(parents=True)
    for rel in REWRITTEN:
        if (root / rel).is_file():
            target = staging / "files" / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / rel, target)
    state = {"episode_index": episode_index, "files": _lerobot_files(root)}
    write_atomic(staging / STATE_FILE, json.dumps(state))
    staging.rename(journal)  # the journal exists whole or not at all


def finish(root: Path) -> None:
    """The save is complete: forget the journal."""
    shutil.rmtree(root / JOURNAL, ignore_errors=True)


def rollback(root: Path) -> int:
    """Put the dataset back as it was before the journaled save; the episode index it was for."""
    journal = root / JOURNAL
    state = json.loads((journal / STATE_FILE).read_text())
    before = set(state["files"])
    for rel in _lerobot_files(root):
        if rel not in before:
            (root / rel).unlink()
    for rel in REWRITTEN:
        saved = journal / "files" / rel
        if saved.is_file():
            shutil.copy2(saved, root / rel)
        elif rel not in before:
            (root / rel).unlink(missing_ok=True)
    for folder in sorted((p for p in root.rglob("*") if p.is_dir()), reverse=True):
        inside = folder.relative_to(root)
        if any(inside.is_relative_to(u) for u in UNTOUCHED) or inside == Path("meta"):
            continue
        if not any(folder.iterdir()):
            folder.rmdir()
    # a record written before the failure goes too: the episode is undone as a whole
    episode_path(root, state["episode_index"]).unlink(missing_ok=True)
    finish(root)
    return int(state["episode_index"])


def recover(root: Path) -> str | None:
    """Finish or undo an interrupted save; a sentence saying which, or None if none was."""
    journal = root / JOURNAL
    shutil.rmtree(journal.with_name(journal.name + ".new"), ignore_errors=True)
    if not journal.exists():
        return None
    state = json.loads((journal / STATE_FILE).read_text())
    index = int(state["episode_index"])
    if episode_path(root, index).is_file():
        finish(root)
        return f"episode {index} had been saved completely; its journal was removed"
    rollback(root)
    return f"episode {index} was being saved when the last session stopped; it was rolled back"
