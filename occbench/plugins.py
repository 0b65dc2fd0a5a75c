"""Plug-ins found by name (an entry-point group) or by import path, with typed options.

Policies (``occbench.policies``) and devices (``occbench.devices``) are both found
here: a name is looked up among the group's entry points, ``package.module:ClassName``
is imported, and ``KEY=VALUE`` options are checked against the class's ``Config``
dataclass field types. Each caller passes the exception its users expect.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import types
import typing
from importlib import metadata
from pathlib import Path
from typing import Any


def entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """Installed plug-ins of a group, by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=group)}


def find(group: str, name: str, kind: str, error: type[Exception]) -> type:
    """The class called ``name`` in ``group``, or at import path ``package.module:ClassName``."""
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            found = getattr(importlib.import_module(module), attr)
        except Exception as exc:  # a module that fails to import names itself
            raise error(f"cannot import {kind} {name!r}: {type(exc).__name__}: {exc}") from None
    else:
        eps = entry_points(group)
        if name not in eps:
            raise error(
                f"unknown {kind} {name!r}; installed: {', '.join(sorted(eps)) or '(none)'} "
                "(or give an import path package.module:ClassName)"
            )
        try:
            found = eps[name].load()
        except Exception as exc:
            raise error(f"cannot load {kind} {name!r}: {type(exc).__name__}: {exc}") from None
    if not isinstance(found, type):
        raise error(f"{kind} {name!r} is a {type(found).__name__}, not a class")
    return found


def convert(value: str, tp: Any, key: str, label: str, kind: str, error: type[Exception]) -> Any:
    """One option string as its field's type (bool, int, float, str, Path, tuple, Optional)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        if value.lower() in ("none", "null", ""):
            return None
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
    try:
        if tp is bool:
            if value.lower() in ("1", "true", "yes", "on", "0", "false", "no", "off"):
                return value.lower() in ("1", "true", "yes", "on")
            raise ValueError(value)
        if tp is int:
            return int(value, 0)
        if tp is float:
            number = float(value)
            if not math.isfinite(number):
                raise ValueError(value)
            return number
        if tp is str:
            return value
        if tp is Path:
            return Path(value)
        if typing.get_origin(tp) is tuple:
            (inner, *_) = typing.get_args(tp)
            return tuple(convert(v, inner, key, label, kind, error) for v in value.split(",") if v)
    except ValueError:
        name = getattr(tp, "__name__", str(tp))
        raise error(f"{kind} option {key!r} of {label!r} must be {name}, got {value!r}") from None
    return value


def make_config(
    config: type, options: dict[str, str], label: str, kind: str, error: type[Exception]
) -> Any:
    """An instance of the ``config`` dataclass from option strings, refusing unknown keys."""
    hints = typing.get_type_hints(config)
    fields = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(options) - fields)
    if unknown:
        known = ", ".join(sorted(fields)) or "(none)"
        raise error(
            f"unknown {kind} option {unknown[0]!r} for {kind} {label!r}; its options: {known}"
        )
    return config(**{k: convert(v, hints[k], k, label, kind, error) for k, v in options.items()})


def parse_options(items: list[str], flag: str, error: type[Exception]) -> dict[str, str]:
    """``["k=v", ...]`` into a dict, refusing items without ``=``."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise error(f"{flag} must be KEY=VALUE, got {item!r}")
        out[key.strip()] = value
    return out
