"""Where task files live, and how a task id or a path becomes a parsed ``Problem``.

Shipped tasks are the ``.bddl`` files under ``tasks/<suite>/`` (installed as the
``occbench.tasks`` package); a task's id is its file name without the suffix.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from occbench.atomic import write_atomic
from occbench.bddl import Problem, parse_file
from occbench.errors import OccbenchError

SUITE_FILE = "suite.json"


class TaskNotFoundError(OccbenchError, LookupError):
    """A task id that no shipped suite has, and that is not a file either."""


def task_root() -> Path:
    """The folder that holds the shipped suites."""
    return Path(str(resources.files("occbench.tasks")))


def suites() -> tuple[str, ...]:
    """Names of the shipped suites (sub-folders of the task root with task files)."""
    return tuple(
        sorted(p.name for p in task_root().iterdir() if p.is_dir() and any(p.glob("*.bddl")))
    )


def task_files(suite: str | None = None) -> dict[str, Path]:
    """``{task_id: path}`` of every shipped task, or of one suite."""
    names = (suite,) if suite else suites()
    if suite and suite not in suites():
        raise TaskNotFoundError(f"no suite {suite!r}; known suites: {', '.join(suites())}")
    return {p.stem: p for name in names for p in sorted((task_root() / name).glob("*.bddl"))}


def resolve(task: str | Path) -> Path:
    """The task file of a task id or a path."""
    path = Path(task)
    if path.suffix == ".bddl" or path.exists():
        if not path.is_file():
            raise TaskNotFoundError(f"{path}: no such task file")
        return path
    files = task_files()
    if str(task) not in files:
        raise TaskNotFoundError(
            f"unknown task {task!r}; known tasks: {', '.join(sorted(files)) or '(none)'}"
        )
    return files[str(task)]


def load(task: str | Path) -> Problem:
    """Parse a task by id or path."""
    return parse_file(resolve(task))


def suite_of(task_file: Path) -> str:
    """The suite a shipped task file belongs to (its folder's name)."""
    return task_file.parent.name


def suite_meta(suite: str) -> dict[str, Any]:
    """A suite's metadata (``tasks/<suite>/suite.json``): per task ``max_steps`` and more."""
    path = task_root() / suite / SUITE_FILE
    if not path.is_file():
        return {"suite": suite, "tasks": {}}
    return json.loads(path.read_text())


def max_steps(task_file: Path) -> int | None:
    """A shipped task's max steps, from its suite's metadata (None: not calibrated)."""
    return suite_meta(suite_of(task_file)).get("tasks", {}).get(task_file.stem, {}).get("max_steps")


def gym_id(task_id: str) -> str:
    """The Gymnasium id of a task: ``occbench/<task_id>-v0`` (a ``/`` in the id becomes ``.``)."""
    return f"occbench/{task_id.replace('/', '.')}-v0"


def write_suite_meta(suite: str, meta: dict[str, Any]) -> Path:
    """Write a suite's metadata atomically."""
    path = task_root() / suite / SUITE_FILE
    return write_atomic(path, json.dumps(meta, indent=2, sort_keys=True) + "\n")


@dataclass(frozen=True)
class TaskInfo:
    """A shipped task as ``occbench tasks`` lists it."""

    id: str
    suite: str
    bddl: Path
    problem: Problem
    max_steps: int | None
    init_states: int

    def as_json(self) -> dict[str, Any]:
        """The listing's JSON object."""
        return {
            "id": self.id,
            "suite": self.suite,
            "instruction": self.problem.language,
            "bddl": str(self.bddl),
            "sha256": self.problem.sha256,
            "max_steps": self.max_steps,
            "init_states": self.init_states,
            "sheet": self.problem.sheet,
        }


def task_info(task_id: str) -> TaskInfo:
    """Everything occbench knows about a shipped task."""
    import numpy as np

    from occbench import init_states

    path = resolve(task_id)
    suite = suite_of(path)
    store = init_states.path_for(path)
    count = 0
    if store.is_file():
        with np.load(store, allow_pickle=False) as z:
            count = int(z["states"].shape[0])
    return TaskInfo(path.stem, suite, path, parse_file(path), max_steps(path), count)
