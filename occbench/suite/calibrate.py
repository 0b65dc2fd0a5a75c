"""A suite's protocol numbers, made and measured: init states, and max steps from the expert.

Init state i of a task is the state right after ``reset(seed=i)`` of its env: the
same on every machine for the same model.

Max steps per task = 1.5 x the expert's longest successful episode over the task's
init states, rounded up to ten (LIBERO sets its limits the same way, by hand).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occbench import catalog, init_states
from occbench.progress import tqdm

MAX_STEPS_FACTOR = 1.5
CALIBRATION_LIMIT = 1000  # policy steps an expert episode may take while calibrating


@dataclass(frozen=True)
class ExpertRun:
    """The scripted expert on every init state of one task."""

    task_id: str
    successes: int
    episodes: int
    longest: int
    steps: tuple[int, ...]

    @property
    def max_steps(self) -> int:
        """1.5x the longest success, rounded up to a multiple of ten."""
        return int(math.ceil(MAX_STEPS_FACTOR * self.longest / 10.0) * 10)


def generate(
    task_file: str | Path, count: int = init_states.DEFAULT_COUNT, progress: bool = True
) -> init_states.InitStates:
    """States right after ``reset(seed=i)`` for i in 0..count-1: the same on every machine."""
    from occbench.env import OccEnv

    env = OccEnv(task_file, cameras=())
    try:
        seeds = np.arange(count)
        states = []
        for seed in tqdm(seeds, desc=Path(task_file).stem, disable=not progress, leave=False):
            env.reset(seed=int(seed))
            states.append(env.get_state())
        return init_states.InitStates(Path(task_file).stem, np.stack(states), seeds, env.model_hash)
    finally:
        env.close()


def make_init_states(task_id: str, count: int = init_states.DEFAULT_COUNT) -> Path:
    """Generate and store a task's init states; returns the file."""
    path = catalog.resolve(task_id)
    return init_states.save(generate(path, count), init_states.path_for(path))


def run_expert(task_id: str, limit: int = CALIBRATION_LIMIT) -> ExpertRun:
    """The scripted expert from each stored init state of a task."""
    from occbench.env import OccEnv
    from occbench.eval.episode import rollout
    from occbench.policies.scripted import ScriptedPolicy

    env = OccEnv(task_id, cameras=())
    policy = ScriptedPolicy()
    steps, wins = [], 0
    try:
        n = len(env.load_init_states())
        bar = tqdm(range(n), desc=f"{task_id} expert", leave=False)
        for i in bar:
            r = rollout(env, policy, task_id, max_steps=limit, init_state=i)
            wins += r.success
            steps.append(r.steps if r.success else -1)
            bar.set_postfix(success=f"{wins}/{i + 1}")
    finally:
        env.close()
    longest = max((s for s in steps if s > 0), default=limit)
    return ExpertRun(task_id, wins, len(steps), longest, tuple(steps))


def calibrate_task(task_id: str) -> ExpertRun:
    """Run the expert on a task's init states and write its max steps into the suite metadata."""
    run = run_expert(task_id)
    suite = catalog.suite_of(catalog.resolve(task_id))
    meta = catalog.suite_meta(suite)
    meta["suite"] = suite
    meta["max_steps_rule"] = (
        f"{MAX_STEPS_FACTOR} x the scripted expert's longest success, rounded up to 10"
    )
    # keep the task's other entries (its best fixed view, written by certify --record)
    meta.setdefault("tasks", {}).setdefault(task_id, {}).update(
        max_steps=run.max_steps,
        expert={"successes": run.successes, "episodes": run.episodes, "longest": run.longest},
    )
    catalog.write_suite_meta(suite, meta)
    return run


def success_rate(run: ExpertRun) -> float:
    """Share of init states the expert solved."""
    return run.successes / run.episodes if run.episodes else float("nan")
