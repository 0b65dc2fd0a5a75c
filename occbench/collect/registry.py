"""Finding devices by name: the entry-point group ``occbench.devices``.

occbench ships ``spacemouse``, ``keyboard``, ``web`` and ``scripted``; another
package adds its own device by declaring an entry point in that group, or a device
is named by import path ``package.module:ClassName``. A device class takes an
optional ``Config`` dataclass, filled from ``KEY=VALUE`` strings here.
"""

from __future__ import annotations

import dataclasses
from importlib import metadata
from typing import Any

from occbench import plugins
from occbench.collect.errors import DeviceNotFound

ENTRY_POINT_GROUP = "occbench.devices"


def entry_points() -> dict[str, metadata.EntryPoint]:
    """Installed devices by name."""
    return plugins.entry_points(ENTRY_POINT_GROUP)


def find(name: str) -> type:
    """The device class called ``name``, or at import path ``package.module:ClassName``."""
    return plugins.find(ENTRY_POINT_GROUP, name, "device", DeviceNotFound)


def build(name: str, options: dict[str, str] | None = None) -> Any:
    """An instance of the device, its ``Config`` filled from ``KEY=VALUE`` strings."""
    cls = find(name)
    config_cls = getattr(cls, "Config", None)
    options = options or {}
    if not (isinstance(config_cls, type) and dataclasses.is_dataclass(config_cls)):
        if options:
            raise DeviceNotFound(f"device {name!r} takes no options, got {sorted(options)}")
        return cls()
    return cls(plugins.make_config(config_cls, options, name, "device", DeviceNotFound))


def parse_options(items: list[str]) -> dict[str, str]:
    """``["k=v", ...]`` into a dict, refusing items without ``=``."""
    return plugins.parse_options(items, "--device-arg", DeviceNotFound)
