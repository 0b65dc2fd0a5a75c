"""Fixed initial states, stored as plain arrays tied to their model.

They are made by ``occbench.suite.calibrate``.

A task's init states live next to its file, in ``init_states/<task_id>.npz``: the
flattened MuJoCo states (``mjSTATE_INTEGRATION``), the reset seeds that made them,
and the hash of the compiled model they belong to. Loading refuses a file whose
model hash differs from the env's: a state is only meaningful for its model.
Files are read with ``allow_pickle=False``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from occbench.atomic import atomic_path
from occbench.errors import InitStateError

DEFAULT_COUNT = 50
MAX_COUNT = 10_000
"""Init states a task may have (``occbench init-states --count``)."""
STATE_DIR = "init_states"


@dataclass(frozen=True)
class InitStates:
    """The init states of one task."""

    task_id: str
    states: np.ndarray
    seeds: np.ndarray
    model_hash: str

    def __len__(self) -> int:
        return len(self.states)


def path_for(task_file: str | Path) -> Path:
    """Where a task file's init states are stored."""
    task_file = Path(task_file)
    return task_file.parent / STATE_DIR / f"{task_file.stem}.npz"


def save(init: InitStates, path: str | Path) -> Path:
    """Write atomically: a reader sees the old file or the new one, never half of one."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(
            f,
            states=init.states,
            seeds=init.seeds,
            model_hash=np.array(init.model_hash),
            task_id=np.array(init.task_id),
        )
    return path


def load(path: str | Path, model_hash: str | None = None) -> InitStates:
    """Read init states; with ``model_hash``, refuse states made for another model."""
    path = Path(path)
    if not path.is_file():
        raise InitStateError(f"{path}: no init states; make them with `occbench init-states`")
    try:
        with np.load(path, allow_pickle=False) as z:
            init = InitStates(
                str(z["task_id"]), z["states"].astype(np.float64), z["seeds"], str(z["model_hash"])
            )
    except (KeyError, ValueError, OSError) as exc:
        raise InitStateError(f"{path}: not an occbench init-state file ({exc})") from None
    if model_hash is not None and init.model_hash != model_hash:
        raise InitStateError(
            f"{path}: made for model {init.model_hash[:12]}, but this build of "
            f"{init.task_id} is model {model_hash[:12]} (task file, object library or "
            f"library versions changed); regenerate with "
            f"`occbench init-states --tasks {init.task_id}`"
        )
    return init
