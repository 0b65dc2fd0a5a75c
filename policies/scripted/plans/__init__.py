"""One module per task, named by its task id; a plan's module is imported when first needed."""

import importlib
import pkgutil


def available() -> list[str]:
    """Task ids that have a plan module."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if m.name != "common")


def load(task_id: str) -> None:
    """Import the plan module of ``task_id`` (which registers its plan); no-op if there is none."""
    if task_id in available():
        importlib.import_module(f"{__name__}.{task_id}")
