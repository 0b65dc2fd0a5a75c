"""Finding policies by name (entry points) or import path, and typing their options.

A policy is a class with a ``Config`` dataclass (every field documented in its
docstring) and a constructor taking that config. It is found through the
entry-point group ``occbench.policies`` (``scripted``, ``noop``, ``random``, ``replay``
ship with occbench; another package adds its own without editing occbench) or by an
import path ``package.module:ClassName``.
"""

from __future__ import annotations

import dataclasses
import importlib
import types
import typing
from importlib import metadata
from pathlib import Path
from typing import Any

ENTRY_POINT_GROUP = "occbench.policies"


class PolicyError(ValueError):
    """A policy that cannot be found, or options it does not take."""


def entry_points() -> dict[str, metadata.EntryPoint]:
    """Installed policies by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def find(name: str) -> type:
    """The policy class called ``name``, or at import path ``package.module:ClassName``."""
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            cls = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise PolicyError(f"cannot import policy {name!r}: {exc}") from None
        return cls
    eps = entry_points()
    if name not in eps:
        raise PolicyError(
            f"unknown policy {name!r}; installed: {', '.join(sorted(eps))} "
            f"(or give an import path package.module:ClassName)"
        )
    return eps[name].load()


def config_class(cls: type) -> type:
    """A policy's config dataclass (an empty one if it declares none)."""
    config = getattr(cls, "Config", None)
    if config is None:
        return dataclasses.make_dataclass(f"{cls.__name__}Config", [])
    if not dataclasses.is_dataclass(config):
        raise PolicyError(f"{cls.__name__}.Config must be a dataclass")
    return config


def _convert(value: str, tp: Any, key: str, policy: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value.lower() in ("none", "null", ""):
            return None
        tp = args[0]
    try:
        if tp is bool:
            if value.lower() in ("1", "true", "yes", "on"):
                return True
            if value.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError(value)
        if tp in (int, float, str):
            return tp(value)
        if tp is Path:
            return Path(value)
        if typing.get_origin(tp) is tuple:
            (inner, *_) = typing.get_args(tp)
            return tuple(_convert(v, inner, key, policy) for v in value.split(",") if v)
    except ValueError:
        name = getattr(tp, "__name__", str(tp))
        raise PolicyError(
            f"policy option {key!r} of {policy!r} must be {name}, got {value!r}"
        ) from None
    return value


def make_config(cls: type, options: dict[str, str], policy: str) -> Any:
    """The policy's config from ``KEY=VALUE`` strings, each checked against its field's type."""
    config = config_class(cls)
    hints = typing.get_type_hints(config)
    fields = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(options) - fields)
    if unknown:
        known = ", ".join(sorted(fields)) or "(none)"
        raise PolicyError(
            f"unknown policy option {unknown[0]!r} for policy {policy!r}; its options: {known}"
        )
    values = {k: _convert(v, hints[k], k, policy) for k, v in options.items()}
    return config(**values)


def parse_policy_args(args: list[str]) -> dict[str, str]:
    """``["k=v", ...]`` into a dict, refusing items without ``=``."""
    out = {}
    for item in args:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise PolicyError(f"--policy-arg must be KEY=VALUE, got {item!r}")
        out[key.strip()] = value
    return out


def build(name: str, options: dict[str, str] | None = None) -> tuple[Any, Any]:
    """An instance of the policy and its config."""
    cls = find(name)
    config = make_config(cls, options or {}, name)
    return cls(config), config


def describe(name: str) -> dict[str, Any]:
    """What ``occbench policies`` shows: name, needs, options with defaults and docs."""
    cls = find(name)
    config = config_class(cls)
    needs = getattr(cls, "needs", None)
    return {
        "name": name,
        "class": f"{cls.__module__}:{cls.__qualname__}",
        "needs": dataclasses.asdict(needs) if needs is not None else None,
        "options": {
            f.name: None if f.default is dataclasses.MISSING else f.default
            for f in dataclasses.fields(config)
        },
        "doc": (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else "",
    }
