"""Where task files live, and how a task id or a path becomes a parsed ``Problem``.

Tasks come in suites. The shipped suites are the ``.bddl`` files under
``tasks/<folder>/`` (installed as the ``occbench.tasks`` package), a task's id its
file name without the suffix, its init states in ``init_states/<id>.npz`` beside it
and its max steps in the folder's ``suite.json``. Other suites register under the
entry-point group ``occbench.task_suites`` (LIBERO's five: ids ``<suite>/<stem>``);
each is an object with the ``TaskSuite`` methods. ``task_files()`` without a suite
lists the shipped suites only; a registered suite is read when it is named.

Looks: one folder's files may form several suites, one per world they are built in.
A ``suite.json`` with a ``looks`` object names them (the occlusion folder: ``occlusion``,
LIBERO's kitchen and objects, provider ``libero``; ``occlusion-lite``, the built-in
objects). Each look has its own provider, init-state folder and per-task entries (max
steps, expert record, best view). A look with ``"bare_ids": true`` (``occlusion-lite``)
keeps the files' stems as its ids (``scene2_bowl``: what every stored run, model hash
and the official board were made with) and also answers to ``<look>/<stem>``; the
others' ids are ``<look>/<stem>`` (``occlusion/scene2_bowl``). A task given by its file
path is a task of the folder's bare look. The provider follows the id: ``OccEnv``
builds a task in its suite's world (``provider_of``).

Companion folders: a folder whose ``suite.json`` says ``"listed": false`` (``tasks/twins/``,
the unoccluded twins of the occlusion tasks) ships its looks as suites that answer when
named (``twin-lite/scene2_bowl``, ``occbench tasks --suite twin-lite``) but that no
listing of the shipped suites includes: they are beside the benchmark, not in it.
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
from occbench.errors import OccbenchError, TaskNotFoundError

SUITE_FILE = "suite.json"
SUITES_GROUP = "occbench.task_suites"
"""The entry-point group suites register under (name: the suite; value: the suite object
or a function returning it)."""


@dataclass(frozen=True)
class TasksConfig:
    """``occbench tasks``: which suite's tasks to list, and how.

    Attributes:
        suite: only this suite's tasks (default: every listed suite's).
        json: print the tasks as JSON.
    """

    suite: str | None = None
    json: bool = False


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

    The shipped suites are the folders of ``tasks/`` (or their looks); a loose task file
    is read as a task of its folder.

    Args:
        folder: the folder of ``.bddl`` files.
        name: the suite's name (default: the folder's).
        look: the ``suite.json`` look this suite is (None: the folder has no looks).
    """

    def __init__(self, folder: Path, name: str | None = None, look: str | None = None) -> None:
        self.folder = Path(folder)
        self.name = name or look or self.folder.name
        self.look = look
        section = self._raw().get("looks", {}).get(look, {}) if look else {}
        if look and not section:
            raise TaskNotFoundError(f"{self.folder / SUITE_FILE}: no look {look!r}")
        self.provider: str | None = section.get("provider")
        """The object provider (world) the suite's tasks are built with (None: the default)."""
        self.bare_ids = bool(section.get("bare_ids", look is None))
        self.states_dir = self.folder / section.get("init_states", init_states_dir())

    def __repr__(self) -> str:
        return f"FolderSuite({str(self.folder)!r}, {self.name!r}, look={self.look!r})"

    def _raw(self) -> dict[str, Any]:
        path = self.folder / SUITE_FILE
        return json.loads(path.read_text()) if path.is_file() else {}

    def task_id(self, stem: str) -> str:
        """The id of the folder's file ``<stem>.bddl`` in this suite."""
        return stem if self.bare_ids else f"{self.name}/{stem}"

    def stem(self, task_id: str) -> str:
        """The file stem of one of the suite's ids (``occlusion/scene2_bowl``: ``scene2_bowl``)."""
        prefix = f"{self.name}/"
        return task_id[len(prefix) :] if task_id.startswith(prefix) else task_id

    def task_files(self) -> dict[str, Path]:
        """``{task_id: path}``: every ``.bddl`` file of the folder."""
        return {self.task_id(p.stem): p for p in sorted(self.folder.glob("*.bddl"))}

    def path(self, task_id: str) -> Path:
        """The task's file."""
        return self.folder / f"{self.stem(task_id)}.bddl"

    def meta(self) -> dict[str, Any]:
        """This suite's ``suite.json`` entries: ``tasks`` (per file stem: ``max_steps``...).

        For a look: the look's section, with the file's shared keys (``max_steps_rule``).
        """
        raw = self._raw()
        if not raw:
            return {"suite": self.name, "tasks": {}}
        if self.look is None:
            return raw
        shared = {k: v for k, v in raw.items() if k not in ("looks", "suite")}
        return {**shared, **raw["looks"][self.look], "suite": self.name}

    def write_meta(self, meta: dict[str, Any]) -> Path:
        """Write ``meta`` (as ``meta()`` returns it) back into ``suite.json`` atomically."""
        path = self.folder / SUITE_FILE
        if self.look is None:
            doc = meta
        else:
            doc = self._raw()
            section = dict(doc["looks"][self.look])
            for key, value in meta.items():
                if key in ("suite", "max_steps_rule"):
                    doc[key] = self.folder.name if key == "suite" else value
                elif key in doc and key not in section and doc[key] == value:
                    continue  # a key the file shares among its looks, as meta() read it
                else:
                    section[key] = value
            doc["looks"][self.look] = section
        return write_atomic(path, json.dumps(doc, indent=2, sort_keys=True) + "\n")

    def entry(self, task_id: str) -> dict[str, Any]:
        """The task's ``suite.json`` entry (``max_steps``, ``expert``, ``best_view``)."""
        return self.meta().get("tasks", {}).get(self.stem(task_id), {})

    def max_steps(self, task_id: str) -> int | None:
        """From ``suite.json`` (written by ``occbench init-states --calibrate``)."""
        return self.entry(task_id).get("max_steps")

    def init_state_file(self, task_id: str) -> Path | None:
        """``<the look's init-state folder>/<stem>.npz``."""
        return self.states_dir / f"{self.stem(task_id)}.npz"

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

    def provenance(self) -> dict[str, Any]:
        """What the run's manifest records of the suite: its folder, look and provider."""
        return {
            "kind": "folder",
            "folder": self.folder.name,
            "look": self.look,
            "provider": self.provider,
            "init_states": self.states_dir.relative_to(self.folder).as_posix(),
            "instruction": ":language",
        }


def init_states_dir() -> str:
    """The init-state folder's name beside a suite's task files."""
    from occbench.init_states import STATE_DIR

    return STATE_DIR


def _looks(folder: Path) -> tuple[str, ...]:
    """The looks a folder's ``suite.json`` names (empty: the folder is one suite)."""
    path = folder / SUITE_FILE
    if not path.is_file():
        return ()
    return tuple(json.loads(path.read_text()).get("looks", {}))


def _listed(folder: Path) -> bool:
    """Whether a task folder's suites are listed (``"listed": false``: a companion folder)."""
    path = folder / SUITE_FILE
    return not path.is_file() or bool(json.loads(path.read_text()).get("listed", True))


def _folders(listed: bool) -> dict[str, tuple[Path, str | None]]:
    """``{suite name: (folder, look)}`` of the task folders that are (not) listed."""
    found: dict[str, tuple[Path, str | None]] = {}
    for folder in sorted(p for p in task_root().iterdir() if p.is_dir()):
        if not any(folder.glob("*.bddl")) or _listed(folder) != listed:
            continue
        for look in _looks(folder) or (None,):
            found[look or folder.name] = (folder, look)
    return found


def _shipped() -> dict[str, tuple[Path, str | None]]:
    """``{suite name: (folder, look)}`` for every shipped (listed) suite."""
    return _folders(True)


def shipped_suites() -> tuple[str, ...]:
    """Names of the shipped suites (task folders of the task root, or their looks)."""
    return tuple(sorted(_shipped()))


def companion_suites() -> tuple[str, ...]:
    """Names of the suites of companion folders: shipped, answering when named, never listed."""
    return tuple(sorted(_folders(False)))


@cache
def registered_suites() -> tuple[str, ...]:
    """Names of the suites registered under ``occbench.task_suites`` (read once: a scan of
    every installed distribution takes a second or more)."""
    return tuple(sorted(ep.name for ep in metadata.entry_points(group=SUITES_GROUP)))


def suites() -> tuple[str, ...]:
    """Every suite's name: the shipped ones, the registered ones, then the companions."""
    shipped = shipped_suites()
    registered = tuple(s for s in registered_suites() if s not in shipped)
    return shipped + registered + tuple(s for s in companion_suites() if s not in shipped)


@cache
def suite(name: str) -> TaskSuite:
    """The suite called ``name``."""
    shipped = {**_folders(False), **_shipped()}
    if name in shipped:
        folder, look = shipped[name]
        return FolderSuite(folder, name, look)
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


def _bare_first() -> list[str]:
    """Shipped suites, those whose ids are bare stems first (they own a file given by path)."""
    names = shipped_suites()
    return sorted(names, key=lambda n: not getattr(suite(n), "bare_ids", True))


def task_files(suite_name: str | None = None) -> dict[str, Path]:
    """``{task_id: path}`` of one suite, or of every shipped suite."""
    names = (suite_name,) if suite_name else shipped_suites()
    return {t: p for name in names for t, p in suite(name).task_files().items()}


def _suite_of_id(task: str) -> tuple[TaskSuite, str] | None:
    """The suite that has task id ``task``, and its id there (None: no suite has it).

    ``<look>/<stem>`` of a bare-id look is that look's ``<stem>``.
    """
    if "/" in task and not task.endswith(".bddl"):
        name = task.split("/", 1)[0]
        if name in suites():
            s = suite(name)
            if isinstance(s, FolderSuite):
                task = s.task_id(s.stem(task))
            return (s, task) if task in s.task_files() else None
    for name in _bare_first():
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
    """A task's problem, by id or path: its suite's (``problem(task_id)``) or its parsed file.

    A suite may give more than the file says: LIBERO's give LIBERO's instruction, made
    from the file name, as ``language`` (:mod:`occbench.libero.instruction`).
    """
    found = find_task(task)
    if found is None:
        return parse_file(resolve(task))  # raises the documented message
    s, task_id = found
    own = getattr(s, "problem", None)
    if callable(own):
        return own(task_id)
    return parse_file(s.path(task_id) if isinstance(s, FolderSuite) else resolve(task))


def find_task(task: str | Path) -> tuple[TaskSuite, str] | None:
    """The suite and task id of a task given by id or by its file (None: no such task).

    A file that no suite lists is a task of the suite a registered suite's
    ``suite_for_file(path)`` names (a file in LIBERO's layout, such as LIBERO-Occ's, is a
    task of a LIBERO suite rooted at its checkout, with its ``.pruned_init``), else of
    its folder (``FolderSuite``).
    """
    found = _suite_of_id(str(task))
    if found is not None:
        return found
    path = Path(task)
    if not path.is_file():
        return None
    for name in _bare_first() + list(registered_suites()):
        try:
            files = suite(name).task_files()
        except OccbenchError:  # a registered suite whose data is not installed
            continue
        for task_id, p in files.items():
            if p.resolve() == path.resolve():
                return suite(name), task_id
    for name in registered_suites():  # a suite that claims files of its layout (LIBERO's)
        claim = getattr(_loaded(name), "suite_for_file", None)
        found = claim(path) if callable(claim) else None
        if found is not None:
            return found
    return FolderSuite(path.parent), path.stem


def _loaded(name: str) -> TaskSuite | None:
    try:
        return suite(name)
    except OccbenchError:
        return None


def suite_of(task_file: Path) -> str:
    """The suite a task file given by path belongs to (of a folder with looks: its bare look)."""
    found = find_task(task_file)
    return found[0].name if found is not None else Path(task_file).parent.name


def provider_of(task: str | Path) -> str | None:
    """The object provider a task id's suite builds it with (None: the default choice).

    The provider follows the id: ``occlusion/scene2_bowl`` is ``libero``,
    ``scene2_bowl`` (``occlusion-lite``) ``builtin``, though both are one file.
    """
    found = find_task(task)
    return getattr(found[0], "provider", None) if found is not None else None


def canonical_id(task: str) -> str:
    """The id a run records for a task (``occlusion-lite/scene2_bowl`` -> ``scene2_bowl``).

    Anything that names no suite's task is returned as given.
    """
    found = _suite_of_id(str(task))
    return found[1] if found is not None else str(task)


def suite_meta(name: str) -> dict[str, Any]:
    """A shipped suite's metadata (its ``suite.json`` section): per task ``max_steps``..."""
    found = suite(name)
    return found.meta() if isinstance(found, FolderSuite) else {"suite": name, "tasks": {}}


def write_suite_meta(name: str, meta: dict[str, Any]) -> Path:
    """Write a shipped suite's metadata atomically (a look's into its section)."""
    found = suite(name)
    if not isinstance(found, FolderSuite):
        raise TaskNotFoundError(f"suite {name!r} is not a shipped folder: it has no suite.json")
    return found.write_meta(meta)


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
    provider: str | None = None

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
            "provider": self.provider,
            "sheet": self.problem.sheet,
        }


def task_info(task: str) -> TaskInfo:
    """Everything occbench knows about a task of a suite."""
    s, task_id = _found(task)
    path = resolve(task) if isinstance(s, FolderSuite) else s.task_files()[task_id]
    own = getattr(s, "problem", None)  # a suite's own problem (LIBERO's instruction)
    return TaskInfo(
        task_id,
        s.name,
        path,
        own(task_id) if callable(own) and not isinstance(s, FolderSuite) else parse_file(path),
        s.max_steps(task_id),
        s.count_init_states(task_id),
        getattr(s, "provider", None),
    )
