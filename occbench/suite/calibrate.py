"""A suite's protocol numbers, made and measured: init states, and max steps from the expert.

Init state i of a task is the state right after ``reset(seed=i)`` of its env: the
same on every machine for the same model.

Max steps per task = 1.5 x the expert's longest successful episode over the task's
init states, rounded up to ten (LIBERO sets its limits the same way, by hand).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from occbench import catalog, init_states
from occbench.progress import tqdm
from occbench.suite.errors import CalibrationError

MAX_STEPS_FACTOR = 1.5


CALIBRATION_LIMIT = 1000  # policy steps an expert episode may take while calibrating


def task_list(text: str) -> tuple[str, ...]:
    """Comma-separated task ids (blanks around each dropped)."""
    return tuple(t.strip() for t in text.split(",") if t.strip())


@dataclass(frozen=True)
class InitStatesConfig:
    """``occbench init-states``: which tasks get fresh init states, how many, and max steps.

    Attributes:
        suite: the suite whose tasks are made (when no tasks are given; default: every
            listed suite's).
        tasks: comma-separated task ids.
        count: init states per task.
        calibrate: also run the scripted expert and write max steps into the suite.
    """

    suite: str | None = None
    tasks: tuple[str, ...] = field(default=(), metadata={"parse": task_list})
    count: int = init_states.DEFAULT_COUNT
    calibrate: bool = False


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
    task: str | Path, count: int = init_states.DEFAULT_COUNT, progress: bool = True
) -> init_states.InitStates:
    """States right after ``reset(seed=i)`` for i in 0..count-1: the same on every machine.

    ``task``: a task id (built in its suite's world: ``occlusion/<stem>`` in LIBERO's,
    with LIBERO's placement) or a file path (the folder's bare look).
    """
    from occbench.env import OccEnv

    found = catalog.find_task(task)
    task_id = found[1] if found is not None else Path(task).stem
    env = OccEnv(task, cameras=())
    try:
        seeds = np.arange(count)
        states = []
        for seed in tqdm(seeds, desc=str(task_id), disable=not progress, leave=False):
            env.reset(seed=int(seed))
            states.append(env.get_state())
        return init_states.InitStates(task_id, np.stack(states), seeds, env.model_hash)
    finally:
        env.close()


def make_init_states(task_id: str, count: int = init_states.DEFAULT_COUNT) -> Path:
    """Generate and store a task's init states (in its suite's init-state folder); the file."""
    catalog.resolve(task_id)  # an unknown task is one line
    found = catalog.find_task(task_id)
    assert found is not None
    suite, canonical = found
    path = suite.init_state_file(canonical)
    if path is None:
        raise init_states.InitStateError(f"{task_id}: its suite {suite.name} stores no init states")
    path.parent.mkdir(parents=True, exist_ok=True)
    return init_states.save(generate(canonical, count), path)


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


def check_calibratable(task_id: str) -> None:
    """Refuse, before any work, a task whose max steps have no suite.json to go into."""
    found = catalog.find_task(task_id)
    try:
        shipped = catalog.suite(found[0].name) if found is not None else None
    except catalog.TaskNotFoundError:
        shipped = None
    if not isinstance(shipped, catalog.FolderSuite):
        raise CalibrationError(
            f"{task_id}: --calibrate writes max steps into a suite's suite.json, and this task "
            "is in no shipped suite; make its init states without --calibrate"
        )


def calibrate_task(task_id: str) -> ExpertRun:
    """Run the expert on a task's init states and write its max steps into the suite metadata.

    An expert that solves none of them sets nothing (``CalibrationError``).
    """
    run = run_expert(task_id)
    if run.successes == 0:
        raise CalibrationError(
            f"{task_id}: the scripted expert solved 0 of {run.episodes} init states; "
            "no max steps written"
        )
    found = catalog.find_task(task_id)
    assert found is not None
    suite, canonical = found
    meta = catalog.suite_meta(suite.name)
    meta["max_steps_rule"] = (
        f"{MAX_STEPS_FACTOR} x the scripted expert's longest success, rounded up to 10"
    )
    # keep the task's other entries (its best fixed view, written by certify --record)
    stem = suite.stem(canonical) if isinstance(suite, catalog.FolderSuite) else canonical
    meta.setdefault("tasks", {}).setdefault(stem, {}).update(
        max_steps=run.max_steps,
        expert={"successes": run.successes, "episodes": run.episodes, "longest": run.longest},
    )
    catalog.write_suite_meta(suite.name, meta)
    return run


def success_rate(run: ExpertRun) -> float:
    """Share of init states the expert solved."""
    return run.successes / run.episodes if run.episodes else float("nan")
