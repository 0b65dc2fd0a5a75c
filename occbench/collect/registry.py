"""Finding devices by name: the entry-point group ``occbench.devices``.

occbench ships ``spacemouse``, ``keyboard``, ``web`` and ``scripted``; another
package adds its own device by declaring an entry point in that group, or a device
is named by import path ``package.module:ClassName``. A device class takes an
optional ``Config`` dataclass, filled from ``KEY=VALUE`` strings here.
"""

from __future__ import annotations

import dataclasses
import importlib
import types
import typing
from importlib import metadata
from typing import Any

from occbench.collect.errors import DeviceNotFound

ENTRY_POINT_GROUP = "occbench.devices"


def entry_points() -> dict[str, metadata.EntryPoint]:
    """Installed devices by name."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def find(name: str) -> type:
    """The device class called ``name``, or at import path ``package.module:ClassName``."""
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise DeviceNotFound(f"cannot import device {name!r}: {exc}") from None
    eps = entry_points()
    if name not in eps:
        raise DeviceNotFound(
            f"unknown device {name!r}; installed: {', '.join(sorted(eps)) or '(none)'} "
            "(or give an import path package.module:ClassName)"
        )
    return eps[name].load()


def _convert(value: str, tp: Any, key: str, device: str) -> Any:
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
        if tp in (float, str):
            return tp(value)
    except ValueError:
        name = getattr(tp, "__name__", str(tp))
        raise DeviceNotFound(
            f"device option {key!r} of {device!r} must be {name}, got {value!r}"
        ) from None
    return value


def build(name: str, options: dict[str, str] | None = None) -> Any:
    """An instance of the device, its ``Config`` filled from ``KEY=VALUE`` strings."""
    cls = find(name)
    config_cls = getattr(cls, "Config", None)
    options = options or {}
    if not (isinstance(config_cls, type) and dataclasses.is_dataclass(config_cls)):
        if options:
            raise DeviceNotFound(f"device {name!r} takes no options, got {sorted(options)}")
        return cls()
    hints = typing.get_type_hints(config_cls)
    fields = {f.name for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(options) - fields)
    if unknown:
        known = ", ".join(sorted(fields)) or "(none)"
        raise DeviceNotFound(
            f"unknown device option {unknown[0]!r} for device {name!r}; its options: {known}"
        )
    values = {k: _convert(v, hints[k], k, name) for k, v in options.items()}
    return cls(config_cls(**values))


def parse_options(items: list[str]) -> dict[str, str]:
    """``["k=v", ...]`` into a dict, refusing items without ``=``."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise DeviceNotFound(f"--device-arg must be KEY=VALUE, got {item!r}")
        out[key.strip()] = value
    return out
