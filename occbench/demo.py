"""``occbench demo``: picture every task, score the scripted expert, build the leaderboard."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occbench import catalog
from occbench.env import OccEnv
from occbench.viz import contact_sheet

DEMO_STEPS = 20
SIZE = 128
"""Image size (pixels, square) of the camera sheet."""
EPISODES = 2
"""Episodes per task of the demo's score run."""
WORKERS = 2


@dataclass(frozen=True)
class DemoConfig:
    """``occbench demo``: where it writes, how big, how many episodes.

    Attributes:
        out: the folder of the camera sheet and the score run.
        size: image size of the camera sheet.
        episodes: episodes per task of the score run.
        workers: episodes of the score run played at once.
    """

    out: Path = Path("demo_out")
    size: int = SIZE
    episodes: int = EPISODES
    workers: int = WORKERS


def run_demo(
    out: str | Path, size: int = SIZE, steps: int = DEMO_STEPS, suite: str = "occlusion-lite"
) -> Path:
    """Step each task of ``suite`` (the built-in look: no LIBERO assets needed) from a seeded
    reset and write ``cameras.png`` in ``out``."""
    rows = []
    for task_id in catalog.task_files(suite):
        t0 = time.perf_counter()
        env = OccEnv(task_id, image_size=size)
        try:
            obs, info = env.reset(seed=0)
            first = obs["agentview"]
            lift = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0, -1.0])
            for _ in range(steps):
                obs, _, _, _, info = env.step(lift)
        finally:
            env.close()
        subgoals = ", ".join(f"{k}={v}" for k, v in info.items())
        print(f"{task_id:16s} built+{steps} steps in {time.perf_counter() - t0:5.1f} s  {subgoals}")
        rows.append(
            (
                f"{task_id}: {env.problem.language}",
                [
                    ("agentview t=0", first),
                    (f"agentview t={steps}", obs["agentview"]),
                    (f"wrist t={steps}", obs["wrist"]),
                ],
            )
        )
    sheet = contact_sheet(rows, Path(out) / "cameras.png", scale=2)
    print(f"wrote {sheet}")
    return sheet


def run_score_demo(out: str | Path, episodes: int = EPISODES, workers: int = WORKERS) -> dict:
    """The main job, small: the scripted expert on the occlusion suite, then the leaderboard."""
    from occbench.eval import leaderboard
    from occbench.eval.score import score
    from occbench.eval.summary import table_rows

    run_dir = Path(out) / "score"
    if run_dir.exists():
        import shutil

        shutil.rmtree(run_dir)
    summary = score(
        "scripted", suite="occlusion-lite", episodes=episodes, workers=workers, out=run_dir
    )
    print(table_rows([summary], list(summary["tasks"])), end="")
    print(f"wrote {run_dir}/ (episodes.jsonl, summary.json, table.md, success.png)")
    md, page = leaderboard.build()
    print(f"wrote {md} and {page}")
    return summary
