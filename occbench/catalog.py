"""Where task files live, and how a task id or a path becomes a parsed ``Problem``.

Tasks come in suites. The shipped suites are the ``.bddl`` files under
``tasks/<suite>/`` (installed as the ``occbench.tasks`` package), a task's id its
file name without the suffix, its init states in ``init_states/<id>.npz`` beside it
and its max steps in the folder's ``suite.json``. Other suites register under the
entry-point group ``occbench.task_suites`` (LIBERO's five: ids ``<suite>/<stem>``);
each is an object with the ``TaskSuite`` methods. ``task_files()`` without a suite
lists the shipped suites only; a registered suite is read when it is named.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import metadata, resources
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from occbench.atomic import write_atomic
from occbench.bddl import Problem, parse_file
from occbench.errors import OccbenchError

SUITE_FILE = "suite.json"
SUITES_GROUP = "occbench.task_suites"
"""The entry-point group suites register under (name: the suite; value: the suite object
or a function returning it)."""


class TaskNotFoundError(OccbenchError, LookupError):
    """A task id that no suite has, and that is not a file either."""


class TaskSuite(Protocol):
    """A set of tasks with their step budgets and init states."""

    name: str

    def task_files(self) -> dict[str, Path]:
        """``{task_id: .bddl path}``, sorted by id."""
        ...

    def max_steps(self, task_id: str) -> int | None:
        """Policy steps an episode of the task may take (None: not calibrated)."""
        ...

    def init_state_file(self, task_id: str) -> Path | None:
        """The file that pins the task's init states (hashed into run manifests)."""
        ...

    def load_init_states(self, task_id: str, env: Any) -> np.ndarray:
        """The task's init states as flattened states of ``env``'s model."""
        ...

    def count_init_states(self, task_id: str) -> int:
        """How many init states the task has (0: none stored)."""
        ...


def task_root() -> Path:
    """The folder that holds the shipped suites."""
    return Path(str(resources.files("occbench.tasks")))


class FolderSuite:
    """A folder of task files with ``init_states/<id>.npz`` and ``suite.json`` beside them.

    The shipped suites are the folders of ``tasks/``; a loose task file is read as a
    task of its folder.
    """

    def __init__(self, folder: Path, name: str | None = None) -> None:
        self.folder = Path(folder)
        self.name = name or self.folder.name

    def task_files(self) -> dict[str, Path]:
        """``{task_id: path}``: every ``.bddl`` file of the folder."""
        return {p.stem: p for p in sorted(self.folder.glob("*.bddl"))}

    def path(self, task_id: str) -> Path:
        """The task's file."""
        return self.folder / f"{task_id}.bddl"

    def meta(self) -> dict[str, Any]:
        """The folder's ``suite.json`` (per task ``max_steps`` and more)."""
        path = self.folder / SUITE_FILE
        if not path.is_file():
            return {"suite": self.name, "tasks": {}}
        return json.loads(path.read_text())

    def max_steps(self, task_id: str) -> int | None:
        """From ``suite.json`` (written by ``occbench init-states --calibrate``)."""
        return self.meta().get("tasks", {}).get(task_id, {}).get("max_steps")

    def init_state_file(self, task_id: str) -> Path | None:
        """``init_states/<task_id>.npz``."""
        from occbench import init_states

        return init_states.path_for(self.path(task_id))

    def load_init_states(self, task_id: str, env: Any) -> np.ndarray:
        """The stored states, refused if they were made for another model."""
        from occbench import init_states

        return init_states.load(self.init_state_file(task_id), env.model_hash).states

    def count_init_states(self, task_id: str) -> int:
        """Rows of the stored file (0 when there is none)."""
        store = self.init_state_file(task_id)
        if store is None or not store.is_file():
            return 0
        with np.load(store, allow_pickle=False) as z:
            return int(z["states"].shape[0])


def shipped_suites() -> tuple[str, ...]:
    """Names of the shipped suites (sub-folders of the task root with task files)."""
    return tuple(
        sorted(p.name for p in task_root().iterdir() if p.is_dir() and any(p.glob("*.bddl")))
    )


def registered_suites() -> tuple[str, ...]:
    """Names of the suites registered under ``occbench.task_suites``."""
    return tuple(sorted(ep.name for ep in metadata.entry_points(group=SUITES_GROUP)))


def suites() -> tuple[str, ...]:
    """Every suite's name: the shipped ones, then the registered ones."""
    shipped = shipped_suites()
    return shipped + tuple(s for s in registered_suites() if s not in shipped)


@cache
def suite(name: str) -> TaskSuite:
    """The suite called ``name``."""
    if name in shipped_suites():
        return FolderSuite(task_root() / name)
    eps = {ep.name: ep for ep in metadata.entry_points(group=SUITES_GROUP)}
    if name not in eps:
        raise TaskNotFoundError(f"no suite {name!r}; known suites: {', '.join(suites())}")
    try:
        found = eps[name].load()
        return found() if callable(found) else found
    except OccbenchError:
        raise
    except Exception as exc:  # a broken plug-in names itself
        raise TaskNotFoundError(f"suite {name!r} ({eps[name].value}): {exc}") from None


def task_files(suite_name: str | None = None) -> dict[str, Path]:
    """``{task_id: path}`` of one suite, or of every shipped suite."""
    names = (suite_name,) if suite_name else shipped_suites()
    return {t: p for name in names for t, p in suite(name).task_files().items()}


def _suite_of_id(task: str) -> tuple[TaskSuite, str] | None:
    """The suite that has task id ``task``, and the id (None: no suite has it)."""
    if "/" in task and not task.endswith(".bddl"):
        name = task.split("/", 1)[0]
        if name in suites() and name not in shipped_suites():
            s = suite(name)
            return (s, task) if task in s.task_files() else None
    for name in shipped_suites():
        s = suite(name)
        if task in s.task_files():
            return s, task
    return None


def resolve(task: str | Path) -> Path:
    """The task file of a task id or a path."""
    path = Path(task)
    found = None if path.suffix == ".bddl" or path.exists() else _suite_of_id(str(task))
    if found is not None:
        s, task_id = found
        return s.task_files()[task_id]
    if path.suffix == ".bddl" or path.exists():
        if not path.is_file():
            raise TaskNotFoundError(f"{path}: no such task file")
        return path
    files = task_files()
    raise TaskNotFoundError(
        f"unknown task {task!r}; known tasks: {', '.join(sorted(files)) or '(none)'} "
        f"(and <suite>/<task> for the suites {', '.join(registered_suites()) or '(none)'})"
    )


def load(task: str | Path) -> Problem:
    """Parse a task by id or path."""
    return parse_file(resolve(task))


def find_task(task: str | Path) -> tuple[TaskSuite, str] | None:
    """The suite and task id of a task given by id or by its file (None: no such task).

    A file that no suite lists is a task of its folder (``FolderSuite``).
    """
    found = _suite_of_id(str(task))
    if found is not None:
        return found
    path = Path(task)
    if not path.is_file():
        return None
    for name in suites():
        try:
            files = suite(name).task_files()
        except OccbenchError:  # a registered suite whose data is not installed
            continue
        for task_id, p in files.items():
            if p.resolve() == path.resolve():
                return suite(name), task_id
    return FolderSuite(path.parent), path.stem


def suite_of(task_file: Path) -> str:
    """The shipped suite a shipped task file belongs to (its folder's name)."""
    return task_file.parent.name


def suite_meta(name: str) -> dict[str, Any]:
    """A shipped suite's metadata (``tasks/<suite>/suite.json``): per task ``max_steps``..."""
    return FolderSuite(task_root() / name).meta()


def write_suite_meta(name: str, meta: dict[str, Any]) -> Path:
    """Write a shipped suite's metadata atomically."""
    path = task_root() / name / SUITE_FILE
    return write_atomic(path, json.dumps(meta, indent=2, sort_keys=True) + "\n")


def _found(task: str | Path) -> tuple[TaskSuite, str]:
    found = find_task(task)
    if found is None:
        resolve(task)  # raises the documented message
        raise TaskNotFoundError(f"{task}: not a task of any suite")
    return found


def max_steps(task: str | Path) -> int | None:
    """A task's max steps from its suite (None: not calibrated)."""
    s, task_id = _found(task)
    return s.max_steps(task_id)


def init_states(task: str | Path, env: Any) -> np.ndarray:
    """A task's init states as flattened states of ``env``'s model."""
    s, task_id = _found(task)
    return s.load_init_states(task_id, env)


def init_state_file(task: str | Path) -> Path | None:
    """The file that pins a task's init states."""
    s, task_id = _found(task)
    return s.init_state_file(task_id)


def init_state_sha256(task: str | Path) -> str | None:
    """sha256 of the file that pins a task's init states (None: no such file)."""
    import hashlib

    path = init_state_file(task)
    if path is None or not Path(path).is_file():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def gym_id(task_id: str) -> str:
    """The Gymnasium id of a task: ``occbench/<task_id>-v0`` (a ``/`` in the id becomes ``.``)."""
    return f"occbench/{task_id.replace('/', '.')}-v0"


@dataclass(frozen=True)
class TaskInfo:
    """A task as ``occbench tasks`` lists it."""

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


def task_info(task: str) -> TaskInfo:
    """Everything occbench knows about a task of a suite."""
    s, task_id = _found(task)
    path = resolve(task) if isinstance(s, FolderSuite) else s.task_files()[task_id]
    return TaskInfo(
        task_id,
        s.name,
        path,
        parse_file(path),
        s.max_steps(task_id),
        s.count_init_states(task_id),
    )
