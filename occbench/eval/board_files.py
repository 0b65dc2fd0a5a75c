"""What a board's pages link to, as paths relative to the board's folder: each row's
episodes and videos, the boards below it (other looks, experiment boards) and the board
it belongs to.

Every link is computed from where the board is, not from where the official one is, so
a board built with ``--root`` elsewhere (a copy of ``leaderboard/``) links its own looks
and experiment boards, and a board under another's ``looks/`` or ``experiments/`` links
back to it; a link is drawn only to a file or folder that exists.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

ROW_EPISODES = ".episodes.jsonl"
"""The suffix of a row's copy of its run's records (``<row>.episodes.jsonl``)."""
ROW_VIDEOS = ".videos"
"""The suffix of the folder of a row's score videos (``<row>.videos/<task>_<episode>.mp4``)."""
SUBMISSIONS = "submissions"
LOOKS_DIR = "looks"
EXPERIMENTS_DIR = "experiments"
BOARD_FILE = "board.json"


def href(path: str) -> str:
    """A relative path as a link target (each part percent-encoded, ``/`` kept)."""
    return quote(path)


@dataclass(frozen=True)
class RowFiles:
    """A row's files, relative to its board's folder: its episodes (None when the row keeps
    none), the folder of its videos (None without) and the videos in it."""

    episodes: str | None
    videos_dir: str | None
    videos: tuple[str, ...]


def row_files(root: Path, row_file: Path) -> RowFiles:
    """The files kept beside a row's ``<row>.json`` in ``root``'s submissions."""
    folder, stem = row_file.parent, row_file.stem
    base = folder.relative_to(root).as_posix()
    episodes = folder / f"{stem}{ROW_EPISODES}"
    videos = folder / f"{stem}{ROW_VIDEOS}"
    clips = sorted(p.name for p in videos.glob("*.mp4")) if videos.is_dir() else []
    return RowFiles(
        episodes=f"{base}/{episodes.name}" if episodes.is_file() else None,
        videos_dir=f"{base}/{videos.name}" if clips else None,
        videos=tuple(f"{base}/{videos.name}/{c}" for c in clips),
    )


def is_board(folder: Path) -> bool:
    """Whether a folder holds a board: a ``board.json``, a built page or ``submissions/``."""
    return (
        (folder / BOARD_FILE).is_file()
        or (folder / "index.html").is_file()
        or (folder / SUBMISSIONS).is_dir()
    )


def looks_below(root: Path) -> list[str]:
    """The look boards under ``root/looks/`` (those with a ``board.json``), by name."""
    return sorted({p.parent.name for p in (root / LOOKS_DIR).glob(f"*/{BOARD_FILE}")})


def experiments_below(root: Path) -> list[str]:
    """The experiment boards under ``root/experiments/`` (a built page or a ``board.json``)."""
    folder = root / EXPERIMENTS_DIR
    found = {p.parent.name for p in folder.glob("*/index.html")}
    found |= {p.parent.name for p in folder.glob(f"*/{BOARD_FILE}")}
    return sorted(found)


def board_above(root: Path, official: Path) -> tuple[str, Path] | None:
    """``(relative path, folder)`` of the board ``root`` belongs to: the one whose ``looks/``
    or ``experiments/`` holds it, or else the official board if it lies under it."""
    here, official = root.resolve(), official.resolve()
    parent = here.parent
    if parent.name in (LOOKS_DIR, EXPERIMENTS_DIR) and is_board(parent.parent):
        return "../..", parent.parent
    if official in here.parents:
        return "/".join([".."] * len(here.relative_to(official).parts)), official
    return None
