"""A task built into an env, or one line that says which file, which line and why not.

``occbench check``, ``certify`` and ``score`` build task files the same way; a file
that cannot be built is one :class:`TaskBuildError` whose message is
``FILE[:LINE:COL]: reason`` (the line of the instance or predicate at fault where the
scene knows it), never a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from occbench.bddl import BDDLError, Problem, SourceSpan
from occbench.errors import OccbenchError, TaskBuildError
from occbench.objects.base import ObjectLibraryError
from occbench.scene.placement import PlacementError


def _where(path: str, span: SourceSpan | None) -> str:
    return f"{path}:{span.line}:{span.col}" if span else path


def instance_span(problem: Problem, instance: str) -> SourceSpan | None:
    """Where ``instance`` is placed in ``:init``, else where it is declared."""
    for p in problem.init:
        if p.args and p.args[0] == instance:
            return p.span
    for d in problem.declarations:
        if d.name == instance:
            return d.span
    return None


def _category_span(problem: Problem, message: str) -> SourceSpan | None:
    """The declaration of the first instance whose category the message names."""
    for d in problem.declarations:
        if f"'{d.category}'" in message:
            return d.span
    return None


def build_error_line(path: str | Path, problem: Problem | None, exc: BaseException) -> str:
    """The one line that reports ``exc``, raised while building ``problem`` from ``path``."""
    where = str(path)
    if isinstance(exc, PlacementError) and problem is not None:
        return f"{_where(where, instance_span(problem, exc.instance))}: {exc}"
    if isinstance(exc, BDDLError):  # located (path:line:col) when the scene knows the predicate
        return str(exc) if exc.line else f"{where}: {exc.message}"
    if isinstance(exc, ObjectLibraryError) and problem is not None:
        return f"{_where(where, _category_span(problem, str(exc)))}: {exc}"
    if isinstance(exc, OccbenchError):
        return f"{where}: {exc}"
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{where}: could not build: {type(exc).__name__}: {first}"


def build_env(task: str | Path, **options: Any) -> Any:
    """``OccEnv(task, **options)``; a file that cannot be built raises :class:`TaskBuildError`.

    Errors of the task's name or text (no such task, a BDDL syntax error) pass through
    as they are: they already say where.
    """
    from occbench import catalog
    from occbench.bddl import BDDLErrors
    from occbench.env import OccEnv

    problem = catalog.load(task)  # unknown tasks and unparsable files raise here, located
    try:
        return OccEnv(task, **options)
    except (catalog.TaskNotFoundError, BDDLErrors):
        raise
    except Exception as exc:  # whatever the file does, one line that names it
        raise TaskBuildError(build_error_line(problem.path or task, problem, exc)) from None
