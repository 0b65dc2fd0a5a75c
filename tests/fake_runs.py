"""Run folders as `occbench score` writes them, with made-up outcomes (for the board tests)."""

import json
from pathlib import Path

from occbench.eval.episode import EpisodeRecord
from occbench.eval.integrity import goal_atoms
from occbench.eval.runner import RUN_FILE, RunSettings, append_record, resolve_max_steps
from occbench.eval.score import manifest
from occbench.eval.summary import write_outputs


def fake_run(path: Path, tasks, *, wins: int, episodes: int, needs=None, tamper=None,
             videos=()) -> Path:  # fmt: skip
    """``wins`` successes (the first init states) per task out of ``episodes``; a failure
    runs to max steps. ``tamper(manifest)`` edits the manifest before it is written;
    ``videos``: names of mp4s to put in its ``videos/``."""
    path.mkdir(parents=True)
    settings = RunSettings(policy="fake", tasks=tasks, episodes=episodes,
                           max_steps=resolve_max_steps(tasks), isolation="process")  # fmt: skip
    info = manifest(settings) if needs is None else manifest(settings, needs)
    if tamper:
        tamper(info)
    (path / RUN_FILE).write_text(json.dumps({"settings": settings.protocol(), "manifest": info}))
    records = []
    for task in tasks:
        atoms = goal_atoms(task)
        for i in range(episodes):
            won = i < wins
            steps = 10 if won else settings.max_steps[task]
            r = EpisodeRecord(task, i, i, i, won, steps, 0.1, dict.fromkeys(atoms, won))
            append_record(path, r)
            records.append(r)
    write_outputs(path, records, "fake", tasks, info)
    if videos:
        (path / "videos").mkdir()
        for name in videos:
            (path / "videos" / name).write_bytes(b"mp4 " + name.encode())
    return path
