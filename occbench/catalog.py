"""Where task files live, and how a task id or a path becomes a parsed ``Problem``.

Shipped tasks are the ``.bddl`` files under ``tasks/<suite>/`` (installed as the
``occbench.tasks`` package); a task's id is its file name without the suffix.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from occbench.bddl import Problem, parse_file


class TaskNotFoundError(LookupError):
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
