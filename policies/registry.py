"""Finding policies by name (entry points) or import path, and typing their options.

A policy is a class with a ``Config`` dataclass (every field documented in its
docstring) and a constructor taking that config. It is found through the
entry-point group ``occbench.policies`` (``scripted``, ``noop``, ``random``, ``replay``
ship with occbench; another package adds its own without editing occbench) or by an
import path ``package.module:ClassName``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from occbench import plugins
from occbench.errors import OccbenchError
from occbench.policies.errors import PolicyError

ENTRY_POINT_GROUP = "occbench.policies"



@dataclass(frozen=True)
class PoliciesConfig:
    """``occbench policies``: how the installed policies are listed.

    Attributes:
        json: print the policies as JSON.
    """

    json: bool = False


def entry_points() -> dict[str, metadata.EntryPoint]:
    """Installed policies by name."""
    return plugins.entry_points(ENTRY_POINT_GROUP)


def find(name: str) -> type:
    """The policy class called ``name``, or at import path ``package.module:ClassName``."""
    return plugins.find(ENTRY_POINT_GROUP, name, "policy", PolicyError)


def config_class(cls: type) -> type:
    """A policy's config dataclass (an empty one if it declares none)."""
    config = getattr(cls, "Config", None)
    if config is None:
        return dataclasses.make_dataclass(f"{cls.__name__}Config", [])
    if not dataclasses.is_dataclass(config):
        raise PolicyError(f"{cls.__name__}.Config must be a dataclass")
    return config


def make_config(cls: type, options: dict[str, str], policy: str) -> Any:
    """The policy's config from ``KEY=VALUE`` strings, each checked against its field's type."""
    return plugins.make_config(config_class(cls), options, policy, "policy", PolicyError)


def parse_policy_args(args: list[str]) -> dict[str, str]:
    """``["k=v", ...]`` into a dict, refusing items without ``=``."""
    return plugins.parse_options(args, "--policy-arg", PolicyError)


def build(name: str, options: dict[str, str] | None = None) -> tuple[Any, Any]:
    """An instance of the policy and its config.

    A class without a ``Config`` takes no options and is built with no argument (the
    minimal policy: ``reset`` and ``act``); one without ``needs`` gets ``Needs()``, the
    documented defaults (agent view and wrist at 128, the proprioceptive state).
    """
    from occbench.policies.base import Needs

    cls = find(name)
    for method in ("reset", "act"):
        if not callable(getattr(cls, method, None)):
            raise PolicyError(f"policy {name!r} has no {method}() method")
    config = make_config(cls, options or {}, name)
    try:
        policy = cls(config) if getattr(cls, "Config", None) is not None else cls()
    except OccbenchError:
        raise
    except (Exception, SystemExit) as exc:  # sys.exit() in a constructor is a failure too
        raise PolicyError(
            f"policy {name!r} failed to start: {type(exc).__name__}: {exc}"
        ) from None
    if getattr(policy, "needs", None) is None:
        policy.needs = Needs(cameras=("agentview", "wrist"))
    check_needs(name, policy.needs)
    return policy, config


def check_needs(name: str, needs: Any) -> None:
    """Refuse ``needs`` that is not a ``Needs`` or whose cameras are not a tuple of names."""
    from occbench.policies.base import Needs

    if not isinstance(needs, Needs):
        raise PolicyError(
            f"policy {name!r}: its needs is a {type(needs).__name__}, not a "
            "occbench.policies.base.Needs"
        )
    cameras = needs.cameras
    if isinstance(cameras, str):
        raise PolicyError(
            f"policy {name!r}: Needs(cameras={cameras!r}) is one string; cameras are a tuple "
            f"of names: Needs(cameras=({cameras!r},))"
        )
    if not isinstance(cameras, (tuple, list)) or not all(isinstance(c, str) for c in cameras):
        raise PolicyError(f"policy {name!r}: Needs(cameras={cameras!r}) is not a tuple of names")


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
